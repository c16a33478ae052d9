#include "bench/solver_bench.h"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <limits>
#include <random>
#include <stdexcept>

#include "bench/bench_support.h"
#include "core/mesh/cotangent.h"
#include "core/numeric/spd_solver.h"

namespace deform::bench {
namespace {

/// Seed of the random right-hand sides (timing does not depend on values).
constexpr unsigned kRhsSeed = 20240601;

/// The cotangent Laplacian restricted to the free vertices: the matrix of
/// ARAP's global step.
Eigen::SparseMatrix<double> freeLaplacian(const BarProblem& problem, const FreeBlock& block) {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(problem.mesh);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(L.nonZeros()));
  for (int col = 0; col < L.outerSize(); ++col) {
    const int fc = block.freeIndex[col];
    if (fc < 0) continue;
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, col); it; ++it) {
      const int fr = block.freeIndex[it.row()];
      if (fr >= 0) entries.emplace_back(fr, fc, it.value());
    }
  }
  const auto n = static_cast<Eigen::Index>(block.vertices.size());
  Eigen::SparseMatrix<double> Lff(n, n);
  Lff.setFromTriplets(entries.begin(), entries.end());
  return Lff;
}

Eigen::MatrixX2d randomRhs(Eigen::Index rows) {
  std::mt19937 rng(kRhsSeed);
  std::uniform_real_distribution<double> uniform(-1, 1);
  Eigen::MatrixX2d B(rows, 2);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = uniform(rng);
  return B;
}

/// Eigen's SimplicialLDLT with its default AMD ordering: the reference the
/// per-iteration target is stated against.
void measureEigenLdlt(const Eigen::SparseMatrix<double>& Lff, int repeats,
                      SolverMeasurements& out) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  out.eigenFactorMs = medianMs(repeats, [&] { ldlt.compute(Lff); });
  if (ldlt.info() != Eigen::Success)
    throw std::runtime_error("Eigen's SimplicialLDLT failed on the free block");
  const Eigen::MatrixX2d B = randomRhs(Lff.rows());
  Eigen::MatrixX2d X;
  out.eigenSolveMs = medianMs(std::max(repeats, kMinSolveSamples), [&] { X = ldlt.solve(B); });
}

void measureSpdSolver(const Eigen::SparseMatrix<double>& Lff, int repeats,
                      SolverMeasurements& out) {
  const SpdSolver solver(Lff);
  const Eigen::MatrixX2d B = randomRhs(Lff.rows());
  Eigen::MatrixX2d X;
  out.spdSolveMs = medianMs(std::max(repeats, kMinSolveSamples), [&] {
    X = B;
    solver.solveInPlace(X);
  });
}

ArapSolveOptions fixedIterations(ArapAcceleration acceleration, int iterations) {
  ArapSolveOptions options;
  options.acceleration = acceleration;
  options.maxIterations = iterations;
  options.tolerance = 0;  // run every iteration
  return options;
}

/// Cold-start reference run: the energy history of every iteration.
void measureEnergies(const ArapDeformer& deformer, const BarProblem& problem,
                     const SolverBenchOptions& options, SchemeMeasurements& out) {
  const ArapResult result = deformer.solve(
      problem.targets, fixedIterations(out.scheme.acceleration, options.referenceIterations));
  out.energy = result.energy;
  out.invertedTriangles = invertedTriangles(problem.mesh, result.vertices);
  out.rejectedAccelerations = result.rejectedAccelerations;
  for (std::size_t k = 1; k < out.energy.size(); ++k)
    if (out.energy[k] > out.energy[k - 1]) out.monotone = false;
}

/// Per-iteration and initial-guess times of every scheme, the schemes
/// interleaved within each repeat so that a busy spell on a shared machine
/// hits them alike.
void measureIterationTimes(const ArapDeformer& deformer, const BarProblem& problem,
                           const SolverBenchOptions& options,
                           std::vector<SchemeMeasurements>& schemes) {
  std::vector<std::vector<double>> perIteration(schemes.size()), initialGuess(schemes.size());
  for (int r = 0; r < options.repeats; ++r)
    for (std::size_t i = 0; i < schemes.size(); ++i) {
      const ArapResult result =
          deformer.solve(problem.targets,
                         fixedIterations(schemes[i].scheme.acceleration, options.timedIterations));
      initialGuess[i].push_back(result.timing.initialGuess);
      if (result.iterations > 0)
        perIteration[i].push_back((result.timing.total - result.timing.initialGuess) /
                                  result.iterations);
    }
  for (std::size_t i = 0; i < schemes.size(); ++i) {
    schemes[i].iterationMs = median(std::move(perIteration[i]));
    schemes[i].initialGuessMs = median(std::move(initialGuess[i]));
  }
}

/// Iterations and wall time of a fresh solve (no warm start) until the
/// energy is within the converged fraction of `reference`.
void measureTimeToConverge(const ArapDeformer& deformer, const BarProblem& problem,
                           double reference, const SolverBenchOptions& options,
                           SchemeMeasurements& out) {
  const double threshold = (1 + options.convergedFraction) * reference;
  out.iterationsToConverge = 0;
  for (std::size_t k = 0; k < out.energy.size(); ++k)
    if (out.energy[k] <= threshold) {
      out.iterationsToConverge = static_cast<int>(k) + 1;
      break;
    }
  if (out.iterationsToConverge == 0) {
    out.msToConverge = std::numeric_limits<double>::quiet_NaN();
    return;
  }
  const ArapSolveOptions solveOptions =
      fixedIterations(out.scheme.acceleration, out.iterationsToConverge);
  out.msToConverge =
      medianMs(options.repeats, [&] { (void)deformer.solve(problem.targets, solveOptions); });
}

}  // namespace

bool isDefault(const Scheme& scheme) {
  return scheme.acceleration == ArapSolveOptions{}.acceleration;
}

const SchemeMeasurements& SolverMeasurements::of(ArapAcceleration acceleration) const {
  for (const SchemeMeasurements& measured : schemes)
    if (measured.scheme.acceleration == acceleration) return measured;
  throw std::out_of_range("no measurements of that scheme");
}

const SchemeMeasurements& SolverMeasurements::ofDefault() const {
  return of(ArapSolveOptions{}.acceleration);
}

SolverMeasurements measurePrecompute(const BarProblem& problem, int repeats,
                                     std::unique_ptr<ArapDeformer>& deformer) {
  SolverMeasurements out;
  out.vertices = problem.mesh.vertexCount();

  // As a session sets pins: on a mesh validated at upload, with its report.
  Mesh2 mesh = problem.mesh;
  const MeshReport report = validateMesh(mesh);
  std::vector<PrecomputeTimings> runs;
  for (int r = 0; r < repeats; ++r) {
    deformer.reset();  // free the previous factor before building the next
    deformer = std::make_unique<ArapDeformer>(mesh, report, problem.pins);
    runs.push_back(deformer->precomputeTimings());
  }
  const auto medianOf = [&runs](double& (*ms)(PrecomputeTimings&)) {
    std::vector<double> samples;
    for (PrecomputeTimings& run : runs) samples.push_back(ms(run));
    return median(std::move(samples));
  };
  for (const PrecomputePhase& phase : kPrecomputePhases)
    phase.ms(out.precomputePhases) = medianOf(phase.ms);
  out.precomputePhases.total = out.precomputeMs =
      medianOf([](PrecomputeTimings& t) -> double& { return t.total; });
  out.freeVertices = deformer->freeCount();
  out.solverName = deformer->solverName();

  const FreeBlock block = freeBlock(problem);
  if (static_cast<int>(block.vertices.size()) != out.freeVertices)
    throw std::runtime_error("the deformer's free block differs from the benchmark's");
  const Eigen::SparseMatrix<double> Lff = freeLaplacian(problem, block);
  measureEigenLdlt(Lff, repeats, out);
  measureSpdSolver(Lff, repeats, out);
  return out;
}

ScheduleMeasurements measureSchedules(const BarProblem& problem, int repeats,
                                      Factorization factorization) {
  ScheduleMeasurements out;
  out.vertices = problem.mesh.vertexCount();
  const FreeBlock block = freeBlock(problem);
  out.freeVertices = static_cast<int>(block.vertices.size());
  const Eigen::SparseMatrix<double> Lff = freeLaplacian(problem, block);
  std::unique_ptr<SpdSolver> solver;
  out.factorMs = medianMs(repeats, [&] {
    solver.reset();  // free the previous factor before building the next
    solver = std::make_unique<SpdSolver>(Lff, factorization);
  });
  out.factorization = solver->factorization();
  out.factorNonZeros = solver->factorNonZeros();
  out.ordering = solver->ordering();
  out.automatic = solver->automaticSchedule();

  const Eigen::MatrixX2d B = randomRhs(Lff.rows());
  Eigen::MatrixX2d sequential = B, subtrees = B;
  solver->solveInPlace(sequential, SolveSchedule::Sequential);  // first touches, untimed
  solver->solveInPlace(subtrees, SolveSchedule::Subtrees);
  out.relativeDifference =
      (sequential - subtrees).lpNorm<Eigen::Infinity>() / sequential.lpNorm<Eigen::Infinity>();
  out.solution = sequential;
  std::vector<double> sequentialSamples, subtreesSamples;
  for (int r = 0; r < std::max(repeats, kMinSolveSamples); ++r)
    for (const SolveSchedule schedule : {SolveSchedule::Sequential, SolveSchedule::Subtrees}) {
      Eigen::MatrixX2d X = B;
      const auto start = Clock::now();
      solver->solveInPlace(X, schedule);
      (schedule == SolveSchedule::Sequential ? sequentialSamples : subtreesSamples)
          .push_back(msSince(start));
    }
  out.sequentialMs = median(std::move(sequentialSamples));
  out.subtreesMs = median(std::move(subtreesSamples));
  return out;
}

SolverMeasurements measureSolver(const BarProblem& problem, const SolverBenchOptions& options,
                                 std::unique_ptr<ArapDeformer>& deformer) {
  SolverMeasurements out = measurePrecompute(problem, options.repeats, deformer);
  for (const Scheme& scheme : kSchemes) out.schemes.emplace_back().scheme = scheme;
  measureIterationTimes(*deformer, problem, options, out.schemes);
  out.referenceEnergy = std::numeric_limits<double>::infinity();
  for (SchemeMeasurements& measured : out.schemes) {
    measureEnergies(*deformer, problem, options, measured);
    if (!measured.energy.empty())
      out.referenceEnergy = std::min(out.referenceEnergy, measured.energy.back());
  }
  for (SchemeMeasurements& measured : out.schemes)
    measureTimeToConverge(*deformer, problem, out.referenceEnergy, options, measured);
  return out;
}

}  // namespace deform::bench

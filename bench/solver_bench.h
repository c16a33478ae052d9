#pragma once
/// Measurements of the ARAP solver on one bar: precomputation, the
/// back-substitution it is measured against, per-iteration cost, energies
/// and time to converge, for each iteration scheme (plain, Anderson, L-BFGS).

#include <memory>
#include <string>
#include <vector>

#include "bench/bar_problem.h"
#include "core/methods/arap.h"
#include "core/numeric/spd_solver.h"

namespace deform::bench {

/// Back-substitutions are cheap and noisy: they take at least this many samples.
inline constexpr int kMinSolveSamples = 21;

struct SolverBenchOptions {
  /// Repeats of every timed measurement; medians are reported.
  int repeats = 5;
  /// Iterations of the per-iteration timing (tolerance 0, so all run).
  int timedIterations = 20;
  /// Iterations of the reference run that defines the converged energy.
  int referenceIterations = 200;
  /// "Converged" means within this fraction of the reference energy.
  double convergedFraction = 0.01;
};

/// One phase of ArapDeformer's precomputation, as the bench names it.
struct PrecomputePhase {
  const char* name;
  /// The phase's entry in a PrecomputeTimings.
  double& (*ms)(PrecomputeTimings&);
  /// True for the phases of the factorization proper (ordering, symbolic, numeric).
  bool factorization = false;
};

/// The phase's figure in `timings`.
inline double phaseMs(const PrecomputePhase& phase, const PrecomputeTimings& timings) {
  PrecomputeTimings copy = timings;
  return phase.ms(copy);
}

/// The phases in the order the constructor runs them.
inline constexpr PrecomputePhase kPrecomputePhases[] = {
    {"mesh validation (none: validated at upload)",
     [](PrecomputeTimings& t) -> double& { return t.validation; }},
    {"pin roles, per-component lists", [](PrecomputeTimings& t) -> double& { return t.pinRoles; }},
    {"half-cotangents", [](PrecomputeTimings& t) -> double& { return t.cells; }},
    {"cotangent Laplacian assembly", [](PrecomputeTimings& t) -> double& { return t.laplacian; }},
    {"fixed-row split (L_ff, L_fk)", [](PrecomputeTimings& t) -> double& { return t.split; }},
    {"factor input (lower triangle copy)",
     [](PrecomputeTimings& t) -> double& { return t.factor.lower; }},
    {"ordering (CHOLMOD analysis)", [](PrecomputeTimings& t) -> double& { return t.factor.ordering; },
     true},
    {"permutation of L_ff", [](PrecomputeTimings& t) -> double& { return t.factor.permute; }},
    {"symbolic analysis", [](PrecomputeTimings& t) -> double& { return t.factor.symbolic; }, true},
    {"numeric factorization", [](PrecomputeTimings& t) -> double& { return t.factor.numeric; },
     true},
    {"factor kept, pivots checked, tree split",
     [](PrecomputeTimings& t) -> double& { return t.factor.keep; }},
    {"pin groups", [](PrecomputeTimings& t) -> double& { return t.pinGroups; }},
    {"per-element cells and corners (on large meshes: waiting, built beside)",
     [](PrecomputeTimings& t) -> double& { return t.cellsWait; }},
    {"waiting for the coarse levels (built beside the factorization)",
     [](PrecomputeTimings& t) -> double& { return t.coarseWait; }},
};

/// An iteration scheme: how the local/global iteration is accelerated.
struct Scheme {
  ArapAcceleration acceleration = ArapAcceleration::None;
  const char* name = "";
};

/// The schemes measured, in table order.
inline constexpr Scheme kSchemes[] = {{ArapAcceleration::None, "plain"},
                                      {ArapAcceleration::Anderson, "Anderson"},
                                      {ArapAcceleration::Lbfgs, "L-BFGS"}};

/// True for the scheme a solve with default options uses.
bool isDefault(const Scheme& scheme);

/// What one iteration scheme does on the bar.
struct SchemeMeasurements {
  Scheme scheme;
  /// Median over repeats of (timing.total − timing.initialGuess) / iterations
  /// of a cold-start solve, ms.
  double iterationMs = 0;
  /// Median timing.initialGuess of those solves: choosing the cold-start pose, ms.
  double initialGuessMs = 0;
  /// Energy after each iteration of the reference run (cold start, at most
  /// referenceIterations; fewer when it stopped, converged to rounding).
  std::vector<double> energy;
  /// Triangles with non-positive signed area at the end of the reference run.
  int invertedTriangles = 0;
  /// Accelerated steps rejected for the plain one in the reference run.
  int rejectedAccelerations = 0;
  /// True when `energy` never increases.
  bool monotone = true;
  /// First iteration count whose energy is within convergedFraction of the
  /// reference energy; 0 when none within referenceIterations.
  int iterationsToConverge = 0;
  /// Median wall time of a cold-start solve of iterationsToConverge iterations, ms.
  double msToConverge = 0;
};

struct SolverMeasurements {
  int vertices = 0;
  int freeVertices = 0;
  std::string solverName;
  /// Median ArapDeformer construction time (its own precomputeMs), ms.
  double precomputeMs = 0;
  /// The median of each phase over the same constructions (total: as precomputeMs).
  PrecomputeTimings precomputePhases;
  /// Eigen's SimplicialLDLT (AMD ordering) on the same free block: median
  /// factorization and median two-column solve, ms.
  double eigenFactorMs = 0;
  double eigenSolveMs = 0;
  /// The project's SpdSolver: median two-column solveInPlace, ms.
  double spdSolveMs = 0;
  /// One entry per kSchemes entry, in the same order.
  std::vector<SchemeMeasurements> schemes;
  /// The lowest of the schemes' final reference energies: the converged
  /// energy all are measured against.
  double referenceEnergy = 0;

  /// The measurements of `acceleration`; throws std::out_of_range if absent.
  const SchemeMeasurements& of(ArapAcceleration acceleration) const;
  /// The measurements of the default scheme.
  const SchemeMeasurements& ofDefault() const;
};

/// SpdSolver's two-column solveInPlace on one bar's free block under each
/// schedule, the schedules alternating within each repeat so that a busy
/// spell on a shared machine hits both alike.
struct ScheduleMeasurements {
  int vertices = 0;
  int freeVertices = 0;
  Factorization factorization = Factorization::Simplicial;
  long factorNonZeros = 0;
  std::string ordering;
  SolveSchedule automatic = SolveSchedule::Sequential;
  /// Median SpdSolver construction (the whole factorization), ms.
  double factorMs = 0;
  /// Median solveInPlace, ms: SolveSchedule::Sequential and ::Subtrees.
  double sequentialMs = 0;
  double subtreesMs = 0;
  /// Largest relative difference of the two schedules' solutions (max norm).
  double relativeDifference = 0;
  /// The sequential solution of the bench's right-hand side, for comparing
  /// factorizations.
  Eigen::MatrixX2d solution;
};

/// Measures the schedules of one factorization of the bar's free block with
/// `repeats` samples of each (at least kMinSolveSamples) and `repeats`
/// constructions.
ScheduleMeasurements measureSchedules(const BarProblem& problem, int repeats,
                                      Factorization factorization = Factorization::Automatic);

/// The precomputation alone: `repeats` constructions of the deformer as a
/// session makes them (the mesh validated once, its report passed), Eigen's
/// factorization of the same free block and both solvers' back-substitutions.
/// Fills vertices, freeVertices, solverName, the precompute and the Eigen /
/// SpdSolver figures; leaves the schemes empty.
/// @param deformer  left holding the last ArapDeformer built
SolverMeasurements measurePrecompute(const BarProblem& problem, int repeats,
                                     std::unique_ptr<ArapDeformer>& deformer);

/// Runs every solver measurement on `problem`. Cost: about
/// (repeats + 2) factorizations and, per scheme, referenceIterations +
/// repeats·(timedIterations + iterations to converge) iterations.
/// @param deformer  left holding the last ArapDeformer built, for later use
SolverMeasurements measureSolver(const BarProblem& problem, const SolverBenchOptions& options,
                                 std::unique_ptr<ArapDeformer>& deformer);

}  // namespace deform::bench

/// deform-spd-bench: SpdSolver on the bench bars' free blocks (the matrix of
/// ARAP's global step). Per bar and factorization (simplicial, supernodal)
/// it prints the factor's size, the factorization's median time and its
/// ratio to the simplicial one's, and the two-column back-substitution
/// sequential against the elimination tree's subtrees on OpenMP's threads,
/// all in the same run, with the schedule SpdSolver picks by itself.
///
///   deform-spd-bench [--sizes 16,30,50,100,158] [--repeats 41] [--no-supernodal]

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "bench/solver_bench.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-spd-bench [--sizes 16,30,50,100,158] [--repeats N] [--no-supernodal]\n"
    "  --sizes LIST     bar rows ny (vertices = ny·(4(ny−1)+1)); default 16,30,50,100,158\n"
    "  --repeats N      samples of each schedule (at least 21), medians reported; default 41\n"
    "  --no-supernodal  the simplicial factorization only\n";

struct SpdBenchOptions {
  std::vector<int> sizes = {16, 30, 50, 100, 158};
  int repeats = 41;
  bool noSupernodal = false;
};

const char* scheduleName(SolveSchedule schedule) {
  switch (schedule) {
    case SolveSchedule::Sequential: return "sequential";
    case SolveSchedule::Subtrees: return "subtrees";
    default: return "automatic";
  }
}

const char* factorizationName(Factorization factorization) {
  return factorization == Factorization::Supernodal ? "supernodal" : "simplicial";
}

int run(const SpdBenchOptions& options) {
  Table table({"vertices", "free", "factorization", "factor entries", "ordering", "factor ms",
               "factor / simplicial", "automatic", "sequential ms", "subtrees ms",
               "sequential / subtrees", "max rel. difference", "vs simplicial"});
  std::vector<Factorization> factorizations = {Factorization::Simplicial};
  if (!options.noSupernodal) factorizations.push_back(Factorization::Supernodal);
  for (int ny : options.sizes) {
    const BarProblem problem = makeBarProblem(ny);
    std::cerr << "bar ny=" << ny << " (" << formatCount(problem.mesh.vertexCount())
              << " vertices)..." << std::flush;
    std::vector<ScheduleMeasurements> measured;
    for (const Factorization factorization : factorizations)
      measured.push_back(measureSchedules(problem, options.repeats, factorization));
    std::cerr << " done\n";
    const ScheduleMeasurements& simplicial = measured.front();
    for (const ScheduleMeasurements& m : measured) {
      char difference[32], versus[32];
      std::snprintf(difference, sizeof difference, "%.1e", m.relativeDifference);
      std::snprintf(versus, sizeof versus, "%.1e",
                    (m.solution - simplicial.solution).lpNorm<Eigen::Infinity>() /
                        simplicial.solution.lpNorm<Eigen::Infinity>());
      table.addRow({formatCount(m.vertices), formatCount(m.freeVertices),
                    factorizationName(m.factorization), formatCount(m.factorNonZeros), m.ordering,
                    formatMs(m.factorMs), formatRatio(m.factorMs / simplicial.factorMs),
                    scheduleName(m.automatic), formatMs(m.sequentialMs), formatMs(m.subtreesMs),
                    formatRatio(m.sequentialMs / m.subtreesMs), difference,
                    &m == &simplicial ? "" : versus});
    }
  }
  std::cout << "deform-spd-bench: SpdSolver's factorizations and solveInPlace (n×2) on the bar's "
               "free block, medians of "
            << options.repeats << " factorizations and "
            << std::max(options.repeats, kMinSolveSamples) << " alternating samples per schedule\n"
            << machineDescription() << "\n"
            << table.toMarkdown();
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-spd-bench", kUsage, [&] {
    SpdBenchOptions options;
    parseFlags(argc, argv,
               {listFlag("--sizes", options.sizes, 2), positiveFlag("--repeats", options.repeats),
                switchFlag("--no-supernodal", options.noSupernodal)});
    return run(options);
  });
}

/// deform-spd-bench: SpdSolver's two-column back-substitution on the bench
/// bars' free blocks (the matrix of ARAP's global step), sequential against
/// the elimination tree's subtrees on OpenMP's threads, both in the same
/// run. Prints per bar the factor's size, the schedule SpdSolver picks by
/// itself, the median of each schedule and their ratio.
///
///   deform-spd-bench [--sizes 16,30,50,100,158] [--repeats 41]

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
    "usage: deform-spd-bench [--sizes 16,30,50,100,158] [--repeats N]\n"
    "  --sizes LIST    bar rows ny (vertices = ny·(4(ny−1)+1)); default 16,30,50,100,158\n"
    "  --repeats N     samples of each schedule (at least 21), medians reported; default 41\n";

struct SpdBenchOptions {
  std::vector<int> sizes = {16, 30, 50, 100, 158};
  int repeats = 41;
};

const char* scheduleName(SolveSchedule schedule) {
  switch (schedule) {
    case SolveSchedule::Sequential: return "sequential";
    case SolveSchedule::Subtrees: return "subtrees";
    default: return "automatic";
  }
}

int run(const SpdBenchOptions& options) {
  Table table({"vertices", "free", "factor entries", "ordering", "automatic", "factor ms",
               "sequential ms", "subtrees ms", "sequential / subtrees", "max rel. difference"});
  for (int ny : options.sizes) {
    const BarProblem problem = makeBarProblem(ny);
    std::cerr << "bar ny=" << ny << " (" << formatCount(problem.mesh.vertexCount())
              << " vertices)..." << std::flush;
    const ScheduleMeasurements m = measureSchedules(problem, options.repeats);
    std::cerr << " done\n";
    char difference[32];
    std::snprintf(difference, sizeof difference, "%.1e", m.relativeDifference);
    table.addRow({formatCount(m.vertices), formatCount(m.freeVertices),
                  formatCount(m.factorNonZeros), m.ordering, scheduleName(m.automatic),
                  formatMs(m.factorMs), formatMs(m.sequentialMs), formatMs(m.subtreesMs),
                  formatRatio(m.sequentialMs / m.subtreesMs), difference});
  }
  std::cout << "deform-spd-bench: SpdSolver::solveInPlace (n×2) on the bar's free block, "
               "medians of "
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
               {listFlag("--sizes", options.sizes, 2), positiveFlag("--repeats", options.repeats)});
    return run(options);
  });
}

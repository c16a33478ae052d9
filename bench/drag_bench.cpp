/// deform-drag-bench: an interactive drag replayed in-process on ArapDeformer.
/// The bench bar's right column moves along a 90° arc in `--steps` requests;
/// the first is a cold start, each later one starts from the previous answer
/// (as a session's deform calls do). Per bar size and solve variant it prints
/// updates per second, how far each answer's energy is above the converged
/// energy for its targets (computed separately, by iterating from the
/// answer), and the first request's time over the median of the others.
///
///   deform-drag-bench [--sizes 50,158] [--steps 60] [--check-every 1]
///                     [--reference-iterations 500]

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "core/methods/arap.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-drag-bench [--sizes 50,158] [--steps 60] [--check-every N]\n"
    "                         [--reference-iterations N]\n"
    "  --sizes LIST                bar rows ny; default 50,158 (9,850 and 99,382 vertices)\n"
    "  --steps N                   requests along the 90° arc; default 60\n"
    "  --check-every N             compare every N-th answer with its converged energy;\n"
    "                              default 1 (all)\n"
    "  --reference-iterations N    iterations from the answer that give the converged\n"
    "                              energy; default 500\n"
    "  --per-request               print each compared request's time and gap\n";

struct DragOptions {
  std::vector<int> sizes = {50, 158};
  int steps = 60;
  int checkEvery = 1;
  int referenceIterations = 500;
  bool perRequest = false;
};

/// A way of answering the drag's requests.
struct Variant {
  std::string name;
  ArapSolveOptions options;
};

struct DragRun {
  std::vector<double> ms;           // per request
  std::vector<double> energy;       // answered energy per request
  std::vector<double> change;       // the answer's relative change
  std::vector<Eigen::MatrixX2d> poses;
};

DragRun runDrag(const ArapDeformer& deformer, const BarProblem& problem, const Variant& variant,
                int steps) {
  DragRun run;
  Eigen::MatrixX2d previous;
  for (int i = 1; i <= steps; ++i) {
    const Eigen::MatrixX2d targets = swungTargets(problem, kSwingDegrees * i / steps);
    const auto start = Clock::now();
    ArapResult result =
        deformer.solve(targets, variant.options, i == 1 ? nullptr : &previous);
    run.ms.push_back(msSince(start));
    run.energy.push_back(result.energy.empty() ? result.initialEnergy : result.energy.back());
    run.change.push_back(result.relativeChange);
    previous = std::move(result.vertices);
    run.poses.push_back(previous);
  }
  return run;
}

/// The converged energy for request i's targets from that run's answer: the
/// answer iterated much further (fine level only, so that the measure does
/// not depend on the variant under test).
double convergedEnergy(const ArapDeformer& deformer, const BarProblem& problem, const DragRun& run,
                       int i, int steps, int iterations) {
  const Eigen::MatrixX2d targets = swungTargets(problem, kSwingDegrees * (i + 1) / steps);
  ArapSolveOptions options;
  options.maxIterations = iterations;
  options.tolerance = 1e-12;
  options.coarseWarmStart = false;
  const ArapResult refined = deformer.solve(targets, options, &run.poses[i]);
  return std::min(run.energy[i], refined.energy.empty() ? INFINITY : refined.energy.back());
}

void measureSize(int ny, const DragOptions& options, const std::vector<Variant>& variants) {
  const BarProblem problem = makeBarProblem(ny);
  std::vector<DragRun> runs;
  // A deformer per variant, as a session gets on setting its pins, so that
  // each first request pays for what a session's first request does.
  for (const Variant& variant : variants) {
    const ArapDeformer fresh(problem.mesh, problem.pins);
    runs.push_back(runDrag(fresh, problem, variant, options.steps));
  }
  const ArapDeformer deformer(problem.mesh, problem.pins);

  std::vector<std::vector<double>> gaps(variants.size());
  for (int i = 0; i < options.steps; ++i) {
    if ((i + 1) % options.checkEvery != 0 && i != 0) continue;
    for (size_t v = 0; v < variants.size(); ++v)
      gaps[v].push_back(runs[v].energy[i] / convergedEnergy(deformer, problem, runs[v], i,
                                                            options.steps,
                                                            options.referenceIterations) -
                        1);
    if (options.perRequest) {
      std::cout << "request " << i + 1;
      for (size_t v = 0; v < variants.size(); ++v)
        std::cout << " | " << formatMs(runs[v].ms[i]) << " ms " << 100 * gaps[v].back() << "%";
      std::cout << "\n";
    }
  }

  std::cout << "\n### " << formatCount(problem.mesh.vertexCount()) << " vertices (ny = " << ny
            << "), " << options.steps << " requests along " << kSwingDegrees << "°\n\n";
  Table table({"variant", "updates/s", "median ms", "first / median of rest", "worst gap",
               "median gap", "median reported change", "updates/s vs " + variants[0].name});
  double baseRate = 0;
  for (size_t v = 0; v < variants.size(); ++v) {
    const DragRun& run = runs[v];
    double total = 0;
    for (double ms : run.ms) total += ms;
    const double rate = 1000.0 * options.steps / total;
    if (v == 0) baseRate = rate;
    const std::vector<double> rest(run.ms.begin() + 1, run.ms.end());
    const double worst = *std::max_element(gaps[v].begin(), gaps[v].end());
    char worstText[32], medianText[32], changeText[32], rateText[32];
    std::snprintf(worstText, sizeof worstText, "%+.3f%%", 100 * worst);
    std::snprintf(medianText, sizeof medianText, "%+.3f%%", 100 * median(gaps[v]));
    std::snprintf(changeText, sizeof changeText, "%.2e", median(run.change));
    std::snprintf(rateText, sizeof rateText, "%.1f", rate);
    table.addRow({run.ms.empty() ? "" : variants[v].name, rateText, formatMs(median(rest)),
                  formatRatio(run.ms[0] / median(rest)), worstText, medianText, changeText,
                  formatRatio(rate / baseRate)});
  }
  std::cout << table.toMarkdown();
}

int run(int argc, char** argv) {
  DragOptions options;
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2), positiveFlag("--steps", options.steps),
              positiveFlag("--check-every", options.checkEvery),
              positiveFlag("--reference-iterations", options.referenceIterations),
              switchFlag("--per-request", options.perRequest)});
  std::cout << machineDescription();

  std::vector<Variant> variants;
  Variant plain{"warm, fine only, 10 it", {}};
  plain.options.coarseWarmStart = false;
  variants.push_back(plain);
  Variant one{"warm, fine only, 1 it", {}};
  one.options.coarseWarmStart = false;
  one.options.maxIterations = 1;
  variants.push_back(one);
  for (int iterations : {10, 2, 1}) {
    Variant coarse{"warm, coarse first, " + std::to_string(iterations) + " it", {}};
    coarse.options.coarseWarmStart = true;
    coarse.options.maxIterations = iterations;
    variants.push_back(coarse);
  }
  for (int ny : options.sizes) measureSize(ny, options, variants);
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  return deform::bench::benchMain("deform-drag-bench", deform::bench::kUsage,
                                  [&] { return deform::bench::run(argc, argv); });
}

/// deform-drag-bench: an interactive drag replayed in-process on ArapDeformer
/// and over binary HTTP on a real deform-server. The bench bar's right column
/// moves along a 90° arc in `--steps` requests; the first is a cold start,
/// each later one starts from the previous answer (as a session's deform
/// calls do). Per bar size and solve variant it prints updates per second,
/// how far each answer's energy is above the converged energy for its targets
/// (computed separately, by iterating from the answer), and the first
/// request's time over the median of the others.
///
///   deform-drag-bench [--sizes 50,158] [--steps 60] [--check-every 1]
///                     [--reference-iterations 500] [--variants LIST]
///                     [--server PATH] [--no-http] [--pause-ms N] [--point-pins]
///
/// With --point-pins it instead drags a bar held by four pins (two near
/// each end), once as vertex pins and once as point pins a little beside
/// the same vertices, with the default options, and prints what point pins
/// cost: precomputation, time per request and per iteration.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "bench/drag_http.h"
#include "bench/server_process.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-drag-bench [--sizes 50,158] [--steps 60] [--check-every N]\n"
    "                         [--reference-iterations N] [--per-request] [--curvature]\n"
    "                         [--variants LIST] [--server PATH] [--no-http] [--pause-ms N]\n"
    "  --sizes LIST                bar rows ny; default 50,158 (9,850 and 99,382 vertices)\n"
    "  --steps N                   requests along the 90° arc; default 60\n"
    "  --check-every N             compare every N-th answer with its converged energy;\n"
    "                              default 1 (all)\n"
    "  --reference-iterations N    iterations from the answer that give the converged\n"
    "                              energy; default 500\n"
    "  --per-request               print each compared request's time and gap (over HTTP\n"
    "                              also the server's own solve, X-Solve-Ms)\n"
    "  --curvature                 the same, with the lowest curvature of the energy at\n"
    "                              each compared answer (ArapDeformer::lowestCurvature:\n"
    "                              < 0 where the answer is no minimum)\n"
    "  --variants LIST             run only these in-process variants (1-based, in the\n"
    "                              table's order)\n"
    "  --server PATH               deform-server for the HTTP run; default\n"
    "                              ../server/deform-server next to this program\n"
    "  --no-http                   skip the drag over binary HTTP\n"
    "  --pause-ms N                over HTTP, wait N ms before each request, as a user\n"
    "                              who pauses (not counted in the times); default 0\n"
    "  --point-pins                compare four vertex pins with four point pins beside\n"
    "                              them instead (in-process, default options)\n";

struct DragOptions {
  std::vector<int> sizes = {50, 158};
  int steps = 60;
  int checkEvery = 1;
  int referenceIterations = 500;
  bool perRequest = false;
  bool curvature = false;
  std::vector<int> variants;  // 1-based indices into the variant list; empty: all
  std::filesystem::path server;
  bool noHttp = false;
  int pauseMs = 0;  // before each HTTP request
  bool pointPins = false;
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
  std::vector<double> startMs, localMs, globalMs;  // ArapResult::timing per request
  std::vector<double> serverMs;                    // over HTTP: X-Solve-Ms per request
  std::vector<int> iterations;
  std::vector<Eigen::MatrixX2d> poses;
};

DragRun runDrag(const ArapDeformer& deformer, const BarProblem& problem, const Variant& variant,
                int steps) {
  DragRun run;
  Eigen::MatrixX2d previous;
  std::shared_ptr<const ArapWarmState> state;  // kept with the answer, as a session does
  for (int i = 1; i <= steps; ++i) {
    const Eigen::MatrixX2d targets = swungTargets(problem, kSwingDegrees * i / steps);
    const auto start = Clock::now();
    ArapResult result = deformer.solve(targets, variant.options, i == 1 ? nullptr : &previous,
                                       state.get());
    run.ms.push_back(msSince(start));
    run.energy.push_back(result.energy.empty() ? result.initialEnergy : result.energy.back());
    run.change.push_back(result.relativeChange);
    run.startMs.push_back(result.timing.initialGuess);
    run.localMs.push_back(result.timing.local);
    run.globalMs.push_back(result.timing.global);
    run.iterations.push_back(result.iterations);
    previous = std::move(result.vertices);
    state = std::move(result.warmState);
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

/// An HTTP run as a DragRun: the answers' energies computed here.
DragRun fromHttp(HttpDragRun http, const ArapDeformer& deformer) {
  DragRun run;
  run.ms = std::move(http.ms);
  run.serverMs = std::move(http.serverMs);
  run.change = std::move(http.relativeChange);
  run.iterations = std::move(http.iterations);
  run.poses = std::move(http.poses);
  for (const Eigen::MatrixX2d& pose : run.poses) run.energy.push_back(deformer.energy(pose));
  return run;
}

/// The median of values[1 …] (the requests after the first), or "–".
std::string laterMedian(const std::vector<double>& values) {
  if (values.size() < 2) return "–";
  return formatMs(median(std::vector<double>(values.begin() + 1, values.end())));
}

void measureSize(int ny, const DragOptions& options, const std::vector<Variant>& variants,
                 const ServerProcess* server) {
  const BarProblem problem = makeBarProblem(ny);
  std::vector<DragRun> runs;
  std::vector<std::string> names;
  // A deformer per variant, as a session gets on setting its pins, so that
  // each first request pays for what a session's first request does.
  for (const Variant& variant : variants) {
    const ArapDeformer fresh(problem.mesh, problem.pins);
    runs.push_back(runDrag(fresh, problem, variant, options.steps));
    names.push_back(variant.name);
  }
  const ArapDeformer deformer(problem.mesh, problem.pins);
  double pinsMs = NAN;
  if (server) {
    HttpDragRun http = runHttpDrag(*server, problem, options.steps, options.pauseMs);
    pinsMs = http.pinsMs;
    runs.push_back(fromHttp(std::move(http), deformer));
    names.push_back("server defaults, binary HTTP");
  }

  std::vector<std::vector<double>> gaps(runs.size());
  for (int i = 0; i < options.steps; ++i) {
    if ((i + 1) % options.checkEvery != 0 && i != 0) continue;
    for (size_t v = 0; v < runs.size(); ++v)
      gaps[v].push_back(runs[v].energy[i] / convergedEnergy(deformer, problem, runs[v], i,
                                                            options.steps,
                                                            options.referenceIterations) -
                        1);
    if (options.perRequest || options.curvature) {
      std::cout << "request " << i + 1;
      for (size_t v = 0; v < runs.size(); ++v) {
        const std::string serverSolve =
            runs[v].serverMs.empty() ? "" : " (server " + formatMs(runs[v].serverMs[i]) + ")";
        std::cout << " | " << formatMs(runs[v].ms[i]) << " ms" << serverSolve << ", "
                  << runs[v].iterations[i]
                  << " it, gap " << formatted("%+.4f%%", 100 * gaps[v].back());
        if (options.curvature)
          std::cout << ", curvature "
                    << formatted("%.3g", deformer.lowestCurvature(runs[v].poses[i]).lowest);
      }
      std::cout << "\n";
    }
  }

  std::cout << "\n### " << formatCount(problem.mesh.vertexCount()) << " vertices (ny = " << ny
            << "), " << options.steps << " requests along " << kSwingDegrees << "°\n\n";
  Table table({"variant", "updates/s", "median ms", "start / local / global ms",
               "median iterations", "first / median of rest", "worst gap", "median gap",
               "answers > 1% above", "median reported change", "updates/s vs " + names[0]});
  double baseRate = 0;
  for (size_t v = 0; v < runs.size(); ++v) {
    const DragRun& run = runs[v];
    double total = 0;
    for (double ms : run.ms) total += ms;
    const double rate = 1000.0 * options.steps / total;
    if (v == 0) baseRate = rate;
    const std::vector<double> rest(run.ms.begin() + 1, run.ms.end());
    const std::vector<double> iterations(run.iterations.begin() + 1, run.iterations.end());
    const long above = std::count_if(gaps[v].begin(), gaps[v].end(), [](double g) { return g > 0.01; });
    table.addRow({names[v], formatted("%.1f", rate), formatMs(median(rest)),
                  run.startMs.empty() ? "server's solve " + laterMedian(run.serverMs)
                                      : laterMedian(run.startMs) + " / " +
                                            laterMedian(run.localMs) + " / " +
                                            laterMedian(run.globalMs),
                  formatted("%.0f", median(iterations)), formatRatio(run.ms[0] / median(rest)),
                  formatted("%+.3f%%", 100 * *std::max_element(gaps[v].begin(), gaps[v].end())),
                  formatted("%+.3f%%", 100 * median(gaps[v])),
                  std::to_string(above) + " of " + std::to_string(gaps[v].size()),
                  formatted("%.2e", median(run.change)), formatRatio(rate / baseRate)});
  }
  std::cout << table.toMarkdown();
  if (server)
    std::cout << "\nOver HTTP: PUT pins (the precomputation) " << formatMs(pinsMs)
              << " ms, client side.\n";
}

/// Four pins, two near each end of the bar, as vertices or as points beside
/// them (a tenth of a grid step up and right, inside a triangle).
std::vector<MeshPin> fourPins(const Mesh2& bar, int ny, bool points) {
  const int nx = 4 * (ny - 1) + 1;
  const double step = 1.0 / (ny - 1);
  std::vector<PinSpec> specs(4);
  const int rows[2] = {(ny - 1) / 4, 3 * (ny - 1) / 4};
  for (int k = 0; k < 4; ++k) {
    const int v = rows[k % 2] * nx + (k < 2 ? 1 : nx - 2);
    if (points)
      specs[k].point = bar.vertices.row(v).transpose() + Eigen::Vector2d(0.1 * step, 0.07 * step);
    else
      specs[k].vertex = v;
  }
  Mesh2 checked = bar;
  return resolvePins(bar, validateMesh(checked), specs);
}

/// The same 90° drag as the main table's, with four pins as vertices and
/// as points.
void measurePointPins(int ny, int steps) {
  const Mesh2 bar = makeBar(ny);
  std::cout << "\n### " << formatCount(bar.vertexCount()) << " vertices (ny = " << ny
            << "), four pins, " << steps << " requests along " << kSwingDegrees << "°\n\n";
  Table table({"pins", "precompute ms", "median request ms", "median iterations",
               "ms per iteration", "per iteration vs vertex pins"});
  double vertexPerIteration = 0;
  for (bool points : {false, true}) {
    const std::vector<MeshPin> pins = fourPins(bar, ny, points);
    const auto start = Clock::now();
    const ArapDeformer deformer(bar, pins);
    const double precompute = msSince(start);
    Eigen::MatrixX2d rest(4, 2);
    for (int p = 0; p < 4; ++p) rest.row(p) = pins[p].rest(bar).transpose();
    std::vector<double> ms, iterations, perIteration;
    Eigen::MatrixX2d pose;
    for (int i = 1; i <= steps; ++i) {
      Eigen::MatrixX2d targets = rest;
      const double angle = kSwingDegrees * i / steps * M_PI / 180;
      Eigen::Matrix2d R;
      R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
      for (int p = 2; p < 4; ++p)
        targets.row(p) = (R * (rest.row(p).transpose() - Eigen::Vector2d(0, 0.5)) +
                          Eigen::Vector2d(0, 0.5)).transpose();
      const auto t0 = Clock::now();
      ArapResult result = deformer.solve(targets, ArapSolveOptions{}, i == 1 ? nullptr : &pose);
      if (i > 1) {
        ms.push_back(msSince(t0));
        iterations.push_back(result.iterations);
        if (result.iterations > 0)
          perIteration.push_back((result.timing.local + result.timing.global) / result.iterations);
      }
      pose = std::move(result.vertices);
    }
    const double each = median(perIteration);
    if (!points) vertexPerIteration = each;
    table.addRow({points ? "4 point pins" : "4 vertex pins", formatMs(precompute), formatMs(median(ms)),
                  formatted("%.0f", median(iterations)), formatMs(each),
                  formatRatio(each / vertexPerIteration)});
  }
  std::cout << table.toMarkdown();
}

int run(int argc, char** argv) {
  DragOptions options;
  options.server = defaultServerPath();
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2), positiveFlag("--steps", options.steps),
              positiveFlag("--check-every", options.checkEvery),
              positiveFlag("--reference-iterations", options.referenceIterations),
              switchFlag("--per-request", options.perRequest),
              switchFlag("--curvature", options.curvature),
              listFlag("--variants", options.variants, 1),
              {"--server", [&](const std::string& path) { options.server = path; }},
              switchFlag("--no-http", options.noHttp),
              positiveFlag("--pause-ms", options.pauseMs),
              switchFlag("--point-pins", options.pointPins)});
  std::cout << machineDescription();
  if (options.pointPins) {
    for (int ny : options.sizes) measurePointPins(ny, options.steps);
    return 0;
  }

  std::vector<Variant> variants;
  Variant before{"plain warm start, 10 it, tolerance 1e-6", {}};
  before.options.coarseWarmStart = false;
  before.options.tolerance = 1e-6;
  variants.push_back(before);
  Variant plainOne{"plain warm start, 1 it", {}};
  plainOne.options.coarseWarmStart = false;
  plainOne.options.maxIterations = 1;
  variants.push_back(plainOne);
  variants.push_back({"defaults: multi-level start, tolerance 1e-3", {}});
  Variant one{"multi-level start, 1 it", {}};
  one.options.maxIterations = 1;
  variants.push_back(one);
  Variant tight{"multi-level start, 10 it, tolerance 1e-6", {}};
  tight.options.tolerance = 1e-6;
  variants.push_back(tight);
  // What the page asks for while a large shape is dragged (web/methods.js).
  Variant start{"multi-level start alone, 0 it", {}};
  start.options.maxIterations = 0;
  variants.push_back(start);
  if (!options.variants.empty()) {
    std::vector<Variant> chosen;
    for (int v : options.variants) {
      if (v > static_cast<int>(variants.size()))
        throw UsageError("--variants: there are " + std::to_string(variants.size()) +
                         " variants");
      chosen.push_back(variants[v - 1]);
    }
    variants = std::move(chosen);
  }
  std::unique_ptr<ServerProcess> server;
  if (!options.noHttp) {
    if (!std::filesystem::exists(options.server))
      throw UsageError("no server at " + options.server.string() + " (--server, or --no-http)");
    // The server runs as scripts/deform.sh run and the container image run it
    // (environment variables already set win).
    ::setenv("OMP_WAIT_POLICY", "PASSIVE", 0);
    ::setenv("MALLOC_ARENA_MAX", "2", 0);
    ::setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 0);
    server = std::make_unique<ServerProcess>(options.server);
  }
  for (int ny : options.sizes) measureSize(ny, options, variants, server.get());
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  return deform::bench::benchMain("deform-drag-bench", deform::bench::kUsage,
                                  [&] { return deform::bench::run(argc, argv); });
}

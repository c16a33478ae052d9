/// deform-methods-bench: the deformation methods other than the iterative
/// ARAP solver — ARAP shape interpolation, two-step ARAP, moving least
/// squares (points and image warps) and the interpolating baselines (affine,
/// thin-plate spline) — on the bench bars and on synthetic images.
///
///   deform-methods-bench [--sizes 16,50,158] [--repeats 5]
///
/// Prints one markdown table per method. Times are medians over repeats;
/// every table has a ratio against a baseline measured in the same run, so
/// that figures can be quoted as ratios across machines. A last column gives
/// the share of the machine's CPU that other processes used while the row
/// was measured, since on a small machine a compile alongside distorts
/// OpenMP timings far beyond its share.
///
/// The bar problem is bench/bar_problem.h's: left column held, right column
/// turned 90° about (0, ½). Pose B of the interpolation is ArapDeformer's
/// solve of it. MLS handles are spread evenly along a rectangle's boundary
/// and dragged by a smooth bend (each turned about the rectangle's left
/// middle by an angle growing linearly with x), so the runs are the same on
/// every platform (no RNG).

#include <sys/resource.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "core/image/image.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"
#include "core/methods/arap_interpolation.h"
#include "core/methods/baselines.h"
#include "core/methods/mls.h"
#include "core/methods/two_step_arap.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-methods-bench [--sizes 16,50,158] [--repeats N]\n"
    "  --sizes LIST   bar rows ny for the mesh tables (976, 9,850, 99,382 vertices for 16, 50,\n"
    "                 158); default 16,50,158. MLS always uses the 99,382 vertices of ny = 158.\n"
    "  --repeats N    samples per timing, medians reported; default 5\n";

/// A call shorter than this is repeated within one sample, so that the
/// clock's resolution and the loop's overhead do not show.
constexpr double kMinSampleMs = 2;
/// Iterations of ArapDeformer that make pose B of the interpolation.
constexpr int kPoseBIterations = 20;
/// MLS points: the bar with this many rows (99,382 vertices).
constexpr int kMlsBarRows = 158;
/// Bend of the MLS handles: the right end turned by this much.
constexpr double kMlsBarBendDegrees = 90;
constexpr double kWarpBendDegrees = 30;
const int kMlsHandleCounts[] = {8, 32};
constexpr int kWarpHandles = 8;
const int kWarpSides[] = {1024, 2048};
/// Cell sizes of the warp, in table order; kBaselineCell is the ratio's base.
const int kWarpCells[] = {4, 8, 16, 1};
constexpr int kBaselineCell = 8;

/// Median wall time of one call of `run`, ms, over `count` samples. One
/// untimed call first warms caches and lazily built state (ArapDeformer's
/// coarse levels of a cold start) and tells how many calls fill a sample of
/// at least kMinSampleMs; a sample's time is divided by its number of calls.
template <class Run>
double medianPerCallMs(int count, Run&& run) {
  const auto start = Clock::now();
  run();
  const double once = msSince(start);
  const int batch =
      once >= kMinSampleMs ? 1 : static_cast<int>(std::ceil(kMinSampleMs / std::max(once, 1e-5)));
  return medianMs(count,
                  [&] {
                    for (int i = 0; i < batch; ++i) run();
                  }) /
         batch;
}

/// Median wall time of constructing an object with `make`, ms, over `count`
/// samples; the last object is left in `out`. The previous object is
/// destroyed before the clock starts, so only construction is timed.
template <class T, class Make>
double medianBuildMs(int count, std::unique_ptr<T>& out, Make&& make) {
  std::vector<double> samples;
  for (int i = 0; i < count; ++i) {
    out.reset();
    const auto start = Clock::now();
    out = make();
    samples.push_back(msSince(start));
  }
  return median(std::move(samples));
}

/// Seconds of CPU time the whole machine has spent busy since boot
/// (/proc/stat: user, nice, system, irq, softirq, steal); negative when
/// unavailable.
double machineBusySeconds() {
  std::ifstream file("/proc/stat");
  std::string label;
  double user, nice, system, idle, iowait, irq, softirq, steal;
  if (!(file >> label >> user >> nice >> system >> idle >> iowait >> irq >> softirq >> steal) ||
      label != "cpu")
    return -1;
  return (user + nice + system + irq + softirq + steal) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

/// Seconds of CPU time used by this process, all threads.
double selfSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const auto seconds = [](const timeval& t) { return t.tv_sec + t.tv_usec / 1e6; };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

/// How much other work ran on the machine during a measurement: on two
/// cores a compile alongside slows OpenMP loops by far more than its share
/// (threads wait at barriers for a descheduled partner), so rows measured
/// then are not comparable. Linux only (/proc/stat).
class CpuWatch {
 public:
  CpuWatch() : machine_(machineBusySeconds()), self_(selfSeconds()), start_(Clock::now()) {}

  /// Share of the machine's CPU capacity (cores × wall time) used by other
  /// processes since construction, ≥ 0; NaN when unknown.
  double otherShare() const {
    const double machine = machineBusySeconds();
    if (machine_ < 0 || machine < 0) return NAN;
    const double other = std::max(0.0, (machine - machine_) - (selfSeconds() - self_));
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    return other / (std::max(msSince(start_), 1.0) / 1000 * cores);
  }

 private:
  double machine_, self_;
  Clock::time_point start_;
};

/// Rows whose otherShare exceeds this are marked as taken on a busy machine.
constexpr double kBusyShare = 0.05;

/// The "others' CPU" cell: "2%", or "31% busy" above kBusyShare.
std::string shareCell(double share) {
  if (!std::isfinite(share)) return "?";
  char text[32];
  std::snprintf(text, sizeof text, "%.0f%%", 100 * share);
  if (share <= kBusyShare) return text;
  return std::string(text) + " busy";
}

/// Throws unless `pose` is finite: a failed solve must not pass for a fast one.
void checkFinite(const Eigen::MatrixX2d& pose, const std::string& what) {
  if (!pose.allFinite()) throw std::runtime_error(what + " returned non-finite positions");
}

/// `count` points spread evenly along the boundary of [x0,x1]×[y0,y1]
/// (counter-clockwise from (x0, y0), half a spacing in), as #count×2.
Eigen::MatrixX2d perimeterPoints(double x0, double y0, double x1, double y1, int count) {
  const double w = x1 - x0, h = y1 - y0, perimeter = 2 * (w + h);
  Eigen::MatrixX2d points(count, 2);
  for (int i = 0; i < count; ++i) {
    double s = (i + 0.5) * perimeter / count;
    Eigen::Vector2d p;
    if (s < w) {
      p = {x0 + s, y0};
    } else if ((s -= w) < h) {
      p = {x1, y0 + s};
    } else if ((s -= h) < w) {
      p = {x1 - s, y1};
    } else {
      s -= w;
      p = {x0, y1 - s};
    }
    points.row(i) = p.transpose();
  }
  return points;
}

/// A smooth bend: each point turned about `centre` by
/// degrees · (x − centre.x) / length.
Eigen::MatrixX2d bent(const Eigen::MatrixX2d& points, const Eigen::Vector2d& centre, double degrees,
                      double length) {
  Eigen::MatrixX2d out(points.rows(), 2);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector2d p = points.row(i).transpose();
    const Eigen::Rotation2Dd turn(degrees * M_PI / 180 * (p.x() - centre.x()) / length);
    out.row(i) = (centre + turn * (p - centre)).transpose();
  }
  return out;
}

/// Rows `rows` of `points`.
Eigen::MatrixX2d gathered(const Eigen::MatrixX2d& points, const std::vector<int>& rows) {
  Eigen::MatrixX2d out(rows.size(), 2);
  for (std::size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = points.row(rows[i]);
  return out;
}

/// What the mesh tables (1, 2 and 5) report for one bar.
struct BarMeasurements {
  int vertices = 0;
  int pins = 0;
  double arapPrecomputeMs = 0;  // ArapDeformer's constructor, one run
  double oneIterationMs = 0;    // one local/global iteration, warm-started
  double tenIterationsMs = 0;   // a cold-started 10-iteration solve
  double interpolatorPrecomputeMs = 0, interpolatorFrameMs = 0, linearBlendMs = 0;
  double twoStepPrecomputeMs = 0, twoStepSolveMs = 0;
  // Two-step ARAP held by the middle vertex of each end column, the left one
  // turned 90°: a plain solve, a pin's first turn (which builds its step-1
  // row), and later turns.
  double endPinsSolveMs = 0, firstTurnMs = 0, turnMs = 0;
  double affinePrecomputeMs = 0, affineFrameMs = 0;
  double tpsPrecomputeMs = 0, tpsFrameMs = 0;
  double otherShare = NAN;  // CpuWatch over the whole bar
};

BarMeasurements measureBar(int ny, int repeats) {
  const BarProblem problem = makeBarProblem(ny);
  const Mesh2& mesh = problem.mesh;
  const CpuWatch watch;
  BarMeasurements out;
  out.vertices = mesh.vertexCount();
  out.pins = static_cast<int>(problem.pins.size());
  std::fprintf(stderr, "bar ny=%d (%s vertices): ARAP...", ny, formatCount(out.vertices).c_str());

  const ArapDeformer deformer(mesh, problem.pins);
  out.arapPrecomputeMs = deformer.precomputeMs();
  ArapSolveOptions poseBOptions;
  poseBOptions.maxIterations = kPoseBIterations;
  poseBOptions.tolerance = 0;
  const Eigen::MatrixX2d poseB = deformer.solve(problem.targets, poseBOptions).vertices;
  checkFinite(poseB, "ArapDeformer::solve");

  // One plain local/global step from the rest pose: no initial guess, no
  // acceleration, so exactly one local step and one global solve.
  ArapSolveOptions one;
  one.maxIterations = 1;
  one.tolerance = 0;
  one.acceleration = ArapAcceleration::None;
  out.oneIterationMs = medianPerCallMs(repeats, [&] {
    checkFinite(deformer.solve(problem.targets, one, &mesh.vertices).vertices,
                "ArapDeformer::solve");
  });
  ArapSolveOptions ten;  // the defaults (L-BFGS), all ten iterations
  ten.maxIterations = 10;
  ten.tolerance = 0;
  out.tenIterationsMs = medianPerCallMs(repeats, [&] {
    checkFinite(deformer.solve(problem.targets, ten).vertices, "ArapDeformer::solve");
  });

  std::fprintf(stderr, " interpolation...");
  std::unique_ptr<ArapInterpolator> interpolator;
  out.interpolatorPrecomputeMs = medianBuildMs(repeats, interpolator, [&] {
    return std::make_unique<ArapInterpolator>(mesh, mesh.vertices, poseB);
  });
  out.interpolatorFrameMs = medianPerCallMs(
      repeats, [&] { checkFinite(interpolator->frame(0.5), "ArapInterpolator::frame"); });
  out.linearBlendMs = medianPerCallMs(
      repeats, [&] { checkFinite(linearBlend(mesh.vertices, poseB, 0.5), "linearBlend"); });
  interpolator.reset();

  std::fprintf(stderr, " two-step...");
  std::unique_ptr<TwoStepArapDeformer> twoStep;
  out.twoStepPrecomputeMs = medianBuildMs(
      repeats, twoStep, [&] { return std::make_unique<TwoStepArapDeformer>(mesh, problem.pins); });
  out.twoStepSolveMs = medianPerCallMs(
      repeats, [&] { checkFinite(twoStep->solve(problem.targets), "TwoStepArapDeformer::solve"); });
  twoStep.reset();
  {
    const int nx = 4 * (ny - 1) + 1;
    const std::vector<int> ends = {(ny / 2) * nx, (ny / 2) * nx + nx - 1};
    const Eigen::MatrixX2d endTargets = gathered(mesh.vertices, ends);
    const std::vector<double> angles = {M_PI / 2, NAN};
    TwoStepArapDeformer turning(mesh, ends);
    out.endPinsSolveMs = medianPerCallMs(
        repeats, [&] { checkFinite(turning.solve(endTargets), "TwoStepArapDeformer::solve"); });
    const auto start = std::chrono::steady_clock::now();
    checkFinite(turning.solveTurning(endTargets, angles), "TwoStepArapDeformer::solveTurning");
    out.firstTurnMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    out.turnMs = medianPerCallMs(repeats, [&] {
      checkFinite(turning.solveTurning(endTargets, angles), "TwoStepArapDeformer::solveTurning");
    });
  }

  std::fprintf(stderr, " baselines...");
  const Eigen::MatrixX2d pinRest = gathered(mesh.vertices, problem.pins);
  std::unique_ptr<AffineInterpolant> affine;
  out.affinePrecomputeMs = medianBuildMs(
      repeats, affine, [&] { return std::make_unique<AffineInterpolant>(pinRest, mesh.vertices); });
  out.affineFrameMs = medianPerCallMs(
      repeats, [&] { checkFinite(affine->solve(problem.targets), "AffineInterpolant::solve"); });
  affine.reset();
  std::unique_ptr<ThinPlateSpline> tps;
  out.tpsPrecomputeMs = medianBuildMs(
      repeats, tps, [&] { return std::make_unique<ThinPlateSpline>(pinRest, mesh.vertices); });
  out.tpsFrameMs = medianPerCallMs(
      repeats, [&] { checkFinite(tps->solve(problem.targets), "ThinPlateSpline::solve"); });
  out.otherShare = watch.otherShare();
  std::fprintf(stderr, " done\n");
  return out;
}

void interpolationTable(const std::vector<BarMeasurements>& bars) {
  Table table({"vertices", "precompute ms", "frame ms", "linear blend ms", "frame / linear",
               "frame / 1 ARAP iteration", "others' CPU"});
  for (const BarMeasurements& m : bars)
    table.addRow({formatCount(m.vertices), formatMs(m.interpolatorPrecomputeMs),
                  formatMs(m.interpolatorFrameMs), formatMs(m.linearBlendMs),
                  formatRatio(m.interpolatorFrameMs / m.linearBlendMs),
                  formatRatio(m.interpolatorFrameMs / m.oneIterationMs), shareCell(m.otherShare)});
  std::cout << "1. ARAP interpolation (ArapInterpolator) from the rest bar to its ARAP bend ("
            << kPoseBIterations << " iterations), times in ms:\n\n"
            << table.toMarkdown()
            << "\nprecompute: the constructor (angles, factorization); frame: frame(0.5); "
               "linear blend: linearBlend(rest, B, 0.5); 1 ARAP iteration: as in table 2.\n\n";
}

void twoStepTable(const std::vector<BarMeasurements>& bars) {
  Table table({"vertices", "pins", "precompute ms", "solve ms", "1 ARAP iteration ms",
               "solve / 1 iteration", "ARAP 10 iterations ms", "ARAP precompute ms",
               "2 pins: solve ms", "first turn ms", "turn ms", "turn / solve", "others' CPU"});
  for (const BarMeasurements& m : bars)
    table.addRow({formatCount(m.vertices), formatCount(m.pins), formatMs(m.twoStepPrecomputeMs),
                  formatMs(m.twoStepSolveMs), formatMs(m.oneIterationMs),
                  formatRatio(m.twoStepSolveMs / m.oneIterationMs), formatMs(m.tenIterationsMs),
                  formatMs(m.arapPrecomputeMs), formatMs(m.endPinsSolveMs), formatMs(m.firstTurnMs),
                  formatMs(m.turnMs), formatRatio(m.turnMs / m.endPinsSolveMs), shareCell(m.otherShare)});
  std::cout << "2. Two-step ARAP (TwoStepArapDeformer) on the bar problem, times in ms:\n\n"
            << table.toMarkdown()
            << "\nprecompute: the constructor (both factorizations); solve: one solve(targets); "
               "1 ARAP iteration: ArapDeformer::solve with maxIterations 1, tolerance 0, no "
               "acceleration, warm-started at rest (one local step, one global solve); ARAP 10 "
               "iterations: the default solver (L-BFGS) cold-started, tolerance 0; ARAP "
               "precompute: ArapDeformer's constructor, one run. 2 pins: the same mesh held by the "
               "middle vertex of each end column instead, at rest: solve(targets); first turn: the "
               "first solveTurning with the left pin at 90° (one run; it builds the pin's step-1 "
               "constraint, a back-substitution); turn: later ones.\n\n";
}

void baselineTable(const std::vector<BarMeasurements>& bars) {
  Table table({"vertices", "pins", "affine precompute ms", "affine frame ms", "affine / two-step",
               "TPS precompute ms", "TPS frame ms", "TPS / two-step", "two-step solve ms",
               "others' CPU"});
  for (const BarMeasurements& m : bars)
    table.addRow({formatCount(m.vertices), formatCount(m.pins), formatMs(m.affinePrecomputeMs),
                  formatMs(m.affineFrameMs), formatRatio(m.affineFrameMs / m.twoStepSolveMs),
                  formatMs(m.tpsPrecomputeMs), formatMs(m.tpsFrameMs),
                  formatRatio(m.tpsFrameMs / m.twoStepSolveMs), formatMs(m.twoStepSolveMs),
                  shareCell(m.otherShare)});
  std::cout << "5. Baselines through the bar problem's pins (both end columns), times in ms:\n\n"
            << table.toMarkdown()
            << "\nframe: one solve(targets) of all vertices; two-step solve: table 2's.\n\n";
}

const char* variantName(MlsVariant variant) {
  switch (variant) {
    case MlsVariant::Rigid:
      return "rigid";
    case MlsVariant::Similarity:
      return "similarity";
    case MlsVariant::Affine:
      return "affine";
  }
  return "?";
}

void mlsTable(int repeats) {
  const Mesh2 bar = makeBar(kMlsBarRows);
  const Eigen::MatrixX2d& points = bar.vertices;
  const double perThousand = 1000.0 / static_cast<double>(points.rows());
  Table table({"variant", "handles", "precompute ms / 1k pts", "deform µs / 1k pts",
               "one-off µs / 1k pts", "deform / one-off", "others' CPU"});
  for (MlsVariant variant : {MlsVariant::Rigid, MlsVariant::Similarity, MlsVariant::Affine}) {
    for (int count : kMlsHandleCounts) {
      std::fprintf(stderr, "MLS %s, %d handles...\n", variantName(variant), count);
      const CpuWatch watch;
      const Eigen::MatrixX2d rest = perimeterPoints(0, 0, 4, 1, count);
      const Eigen::MatrixX2d targets = bent(rest, Eigen::Vector2d(0, 0.5), kMlsBarBendDegrees, 4.0);
      MlsOptions options;
      options.variant = variant;
      std::unique_ptr<MlsDeformer> deformer;
      const double buildMs = medianBuildMs(
          repeats, deformer, [&] { return std::make_unique<MlsDeformer>(rest, points, options); });
      const double deformMs = medianPerCallMs(
          repeats, [&] { checkFinite(deformer->solve(targets), "MlsDeformer::solve"); });
      deformer.reset();
      const double oneOffMs = medianPerCallMs(
          repeats, [&] { checkFinite(mlsDeform(rest, targets, points, options), "mlsDeform"); });
      table.addRow({variantName(variant), std::to_string(count), formatMs(buildMs * perThousand),
                    formatMs(1000 * deformMs * perThousand),
                    formatMs(1000 * oneOffMs * perThousand), formatRatio(deformMs / oneOffMs),
                    shareCell(watch.otherShare())});
    }
  }
  std::cout << "3. MLS on the " << formatCount(points.rows())
            << " bar vertices (α = 1), per 1,000 points:\n\n"
            << table.toMarkdown()
            << "\nprecompute: MlsDeformer's constructor; deform: MlsDeformer::solve(targets); "
               "one-off: mlsDeform(rest, targets, points). Handles evenly on the bar's boundary, "
               "dragged by a bend turning the right end "
            << kMlsBarBendDegrees << "° about (0, ½).\n\n";
}

/// A side×side RGBA picture: red across, green down, blue constant, with a
/// fully transparent disk (radius side/5) at the centre.
ImageRgba8 syntheticImage(int side) {
  ImageRgba8 image;
  image.width = image.height = side;
  image.pixels.resize(4 * static_cast<std::size_t>(side) * side);
  const double centre = 0.5 * side, radius = 0.2 * side;
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      std::uint8_t* pixel = &image.pixels[4 * (static_cast<std::size_t>(y) * side + x)];
      const double dx = x + 0.5 - centre, dy = y + 0.5 - centre;
      pixel[0] = static_cast<std::uint8_t>(255 * x / (side - 1));
      pixel[1] = static_cast<std::uint8_t>(255 * y / (side - 1));
      pixel[2] = 128;
      pixel[3] = dx * dx + dy * dy < radius * radius ? 0 : 255;
    }
  return image;
}

void warpTable(int repeats) {
  Table table({"image", "cell px", "warp ms", "ms / Mpx", "/ cell 8", "others' CPU"});
  for (int side : kWarpSides) {
    const ImageRgba8 image = syntheticImage(side);
    const Eigen::MatrixX2d rest =
        perimeterPoints(0.1 * side, 0.3 * side, 0.9 * side, 0.7 * side, kWarpHandles);
    const Eigen::MatrixX2d targets =
        bent(rest, Eigen::Vector2d(0.1 * side, 0.5 * side), kWarpBendDegrees, 0.8 * side);
    const double megapixels = double(side) * side / 1e6;
    std::vector<double> warpMs, shares;
    double baselineMs = NAN;
    for (int cell : kWarpCells) {
      std::fprintf(stderr, "warp %d², cell %d...\n", side, cell);
      MlsWarpOptions options;
      options.cellSize = cell;
      const CpuWatch watch;
      warpMs.push_back(medianPerCallMs(repeats, [&] {
        const ImageRgba8 warped = warpImage(image, rest, targets, options);
        if (warped.pixels.size() != image.pixels.size())
          throw std::runtime_error("warpImage returned the wrong size");
      }));
      shares.push_back(watch.otherShare());
      if (cell == kBaselineCell) baselineMs = warpMs.back();
    }
    for (std::size_t i = 0; i < warpMs.size(); ++i)
      table.addRow({std::to_string(side) + "×" + std::to_string(side),
                    std::to_string(kWarpCells[i]), formatMs(warpMs[i]),
                    formatMs(warpMs[i] / megapixels), formatRatio(warpMs[i] / baselineMs),
                    shareCell(shares[i])});
  }
  std::cout << "4. MLS image warp (warpImage, rigid, " << kWarpHandles
            << " handles), ms per megapixel (10⁶ px):\n\n"
            << table.toMarkdown()
            << "\nA synthetic RGBA gradient with a transparent disk; handles evenly on the "
               "boundary of the box [0.1, 0.9]×[0.3, 0.7] of the image, dragged by a bend "
               "turning its right side "
            << kWarpBendDegrees
            << "° about its left middle. cell 1 evaluates MLS at every pixel.\n\n";
}

struct MethodsOptions {
  std::vector<int> sizes = {16, 50, 158};
  int repeats = 5;
};

MethodsOptions parseArguments(int argc, char** argv) {
  MethodsOptions options;
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2), positiveFlag("--repeats", options.repeats)});
  return options;
}

int run(const MethodsOptions& options) {
  std::cout << "deform-methods-bench: interpolation, two-step ARAP, MLS and baselines\n"
            << machineDescription() << "samples per timing: " << options.repeats
            << ", medians reported; calls under " << kMinSampleMs
            << " ms are repeated within a sample and the time divided; others' CPU: the "
               "share of the machine's CPU time used by other processes while a row was "
               "measured (\"busy\" above "
            << 100 * kBusyShare << "%: not comparable)\n\n";
  std::vector<BarMeasurements> bars;
  for (int ny : options.sizes) bars.push_back(measureBar(ny, options.repeats));
  interpolationTable(bars);
  twoStepTable(bars);
  mlsTable(options.repeats);
  warpTable(options.repeats);
  baselineTable(bars);
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-methods-bench", kUsage, [&] { return run(parseArguments(argc, argv)); });
}

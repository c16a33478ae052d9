/// deform-skinning-bench: bounded biharmonic weights and linear blend
/// skinning on the bench bars. Per bar size and handle count it measures the
/// weight computation (with its KKT residual and QP passes)
/// against the unconstrained biharmonic solve of the same handles (one
/// factorization, one solve per handle) and against itself on one thread,
/// measured in the same run, and the per-frame blend time; it prints one
/// markdown table.
///
///   deform-skinning-bench [--sizes 16,50] [--handles 4,16] [--placement midline,hard,random]
///                         [--repeats 3] [--exact] [--no-serial]
///
/// Handles are the vertices nearest points placed on the bar [0,4]×[0,1]:
/// - midline: (4i/(H−1), ½), i = 0 … H−1, evenly along the midline;
/// - hard: the same line with the end handles moved in to x = 0.05 and 3.95
///   and the others at x = 4i/H (4 handles: 0.05, 1, 2, 3.95), so that the
///   gaps are uneven and the end handles' weights have short, steep supports;
/// - random: uniform in [0.05, 3.95]×[0.1, 0.9] from a fixed seed, each at
///   least 0.2 from the others.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/shapes.h"
#include "core/numeric/spd_solver.h"
#include "core/skinning/bbw.h"
#include "core/skinning/handles.h"
#include "core/skinning/lbs.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-skinning-bench [--sizes 16,50] [--handles 4,16] [--placement LIST]\n"
    "                             [--repeats N] [--exact] [--no-serial]\n"
    "  --sizes LIST      bar rows ny (976, 9,850, 99,382 vertices for 16, 50, 158); default 16,50\n"
    "  --handles LIST    point handles; default 4,16\n"
    "  --placement LIST  where the handles are, any of midline, hard, random (fixed seed);\n"
    "                    default midline\n"
    "  --repeats N       repeats of the blend timing (the weights are computed once); default 3\n"
    "  --exact           also solve each QP to a KKT residual of 1e-9 and print the largest\n"
    "                    difference of the weights from those (slow: a few times the BBW time)\n"
    "  --no-serial       skip the one-thread run of the weights\n";

const std::vector<std::string> kPlacements = {"midline", "hard", "random"};

/// `count` handle points of a placement (see the file comment).
std::vector<Eigen::Vector2d> handlePoints(const std::string& placement, int count) {
  std::vector<Eigen::Vector2d> points;
  if (placement == "midline") {
    for (int i = 0; i < count; ++i) points.emplace_back(4.0 * i / (count - 1), 0.5);
  } else if (placement == "hard") {
    for (int i = 0; i < count; ++i)
      points.emplace_back(i == 0 ? 0.05 : i == count - 1 ? 3.95 : 4.0 * i / count, 0.5);
  } else {
    // mt19937's sequence is fixed by the standard (the distributions' are
    // not), so the points are the same with any standard library.
    std::mt19937 random(20111);
    const auto uniform = [&](double low, double high) {
      return low + (high - low) * (static_cast<double>(random()) / 4294967296.0);
    };
    constexpr double kMinimumSeparation = 0.2;
    constexpr int kMaximumDraws = 100000;  // about 60 points fit that far apart
    for (int draws = 0; static_cast<int>(points.size()) < count; ++draws) {
      if (draws == kMaximumDraws)
        throw UsageError("--placement random: too many handles to keep them 0.2 apart");
      const Eigen::Vector2d p(uniform(0.05, 3.95), uniform(0.1, 0.9));
      bool apart = true;
      for (const Eigen::Vector2d& q : points) apart &= (p - q).norm() >= kMinimumSeparation;
      if (apart) points.push_back(p);
    }
  }
  return points;
}

std::vector<Handle> placedHandles(const Mesh2& bar, const std::string& placement, int count) {
  Mesh2 mesh = bar;
  const MeshReport report = validateMesh(mesh);
  std::vector<HandleSpec> specs;
  for (const Eigen::Vector2d& p : handlePoints(placement, count)) {
    specs.emplace_back();
    specs.back().point = p;
  }
  return resolveHandles(mesh, report, specs);
}

/// The unconstrained biharmonic weights of the same handles: Q_ff factored
/// once, one solve per handle. The floor under any bounded method.
double unconstrainedMs(const Mesh2& bar, const std::vector<Handle>& handles) {
  const auto start = Clock::now();
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(bar);
  const Eigen::VectorXd mass = lumpedMass(bar);
  const Eigen::SparseMatrix<double> Q = L * mass.cwiseInverse().asDiagonal() * L;
  std::vector<int> index(bar.vertexCount(), 0);
  Eigen::MatrixXd boundary = Eigen::MatrixXd::Zero(bar.vertexCount(), handles.size());
  for (size_t j = 0; j < handles.size(); ++j)
    for (int v : handles[j].vertices) {
      index[v] = -1;
      boundary(v, j) = 1;
    }
  int free = 0;
  for (int& i : index) i = i < 0 ? -1 : free++;
  std::vector<Eigen::Triplet<double>> ff, fk;
  for (int c = 0; c < Q.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(Q, c); it; ++it) {
      if (index[it.row()] < 0) continue;
      if (index[c] >= 0)
        ff.emplace_back(index[it.row()], index[c], it.value());
      else
        fk.emplace_back(index[it.row()], c, it.value());
    }
  Eigen::SparseMatrix<double> Qff(free, free), Qfk(free, bar.vertexCount());
  Qff.setFromTriplets(ff.begin(), ff.end());
  Qfk.setFromTriplets(fk.begin(), fk.end());
  const SpdSolver solver(Qff);
  const Eigen::MatrixXd W = solver.solve(-(Qfk * boundary));
  if (!W.allFinite()) throw std::runtime_error("unconstrained solve failed");
  return msSince(start);
}

struct SkinningOptions {
  std::vector<int> sizes = {16, 50};
  std::vector<int> handleCounts = {4, 16};
  std::vector<std::string> placements = {"midline"};
  int repeats = 3;
  bool exact = false;
  bool serial = true;
};

/// A comma-separated list of placement names.
std::vector<std::string> parsePlacements(const std::string& text) {
  std::vector<std::string> names;
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const std::size_t end = std::min(text.find(',', begin), text.size());
    names.push_back(text.substr(begin, end - begin));
    if (std::find(kPlacements.begin(), kPlacements.end(), names.back()) == kPlacements.end())
      throw UsageError("--placement: unknown placement \"" + names.back() + "\"");
    begin = end + 1;
  }
  return names;
}

SkinningOptions parseArguments(int argc, char** argv) {
  SkinningOptions options;
  bool noSerial = false;
  std::string placements;
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2), listFlag("--handles", options.handleCounts, 2),
              textFlag("--placement", placements), positiveFlag("--repeats", options.repeats),
              switchFlag("--exact", options.exact), switchFlag("--no-serial", noSerial)});
  if (!placements.empty()) options.placements = parsePlacements(placements);
  options.serial = !noSerial;
  return options;
}

/// One row of the table: the weights of `count` handles placed by
/// `placement` on `bar`.
std::vector<std::string> measureRow(const SkinningOptions& options, const Mesh2& bar,
                                    const std::string& placement, int count) {
  const std::vector<Handle> handles = placedHandles(bar, placement, count);
  const double floorMs = unconstrainedMs(bar, handles);
  const BbwResult bbw = boundedBiharmonicWeights(bar, handles);
  std::string serial = "—", serialRatio = "—";
  if (options.serial) {
    BbwOptions oneThread;
    oneThread.threads = 1;
    const double serialMs = boundedBiharmonicWeights(bar, handles, oneThread).milliseconds;
    serial = formatMs(serialMs);
    serialRatio = formatRatio(serialMs / bbw.milliseconds);
  }
  std::string error = "—";
  if (options.exact) {
    BbwOptions reference;
    reference.tolerance = 1e-9;
    reference.maxIterations = 2000;
    error = formatted("%.1e",
                      (boundedBiharmonicWeights(bar, handles, reference).weights - bbw.weights)
                          .cwiseAbs()
                          .maxCoeff());
  }
  const LinearBlendSkinning lbs(bar.vertices, bbw.weights);
  std::vector<Affine2> transforms(count);
  for (int j = 0; j < count; ++j)
    transforms[j] = similarityAbout(handles[j], {0.1 * j, 0.05 * j}, 5.0 * j, 1.0);
  Eigen::MatrixX2d frame;
  const double frameMs =
      medianMs(std::max(options.repeats, 5), [&] { frame = lbs.deform(transforms); });
  return {formatCount(bar.vertexCount()), std::to_string(count), placement,
          formatMs(bbw.milliseconds), formatMs(floorMs), formatRatio(bbw.milliseconds / floorMs),
          serial, serialRatio, formatted("%.0e", bbw.tolerance),
          formatted("%.1e", bbw.kktResidual), formatCount(bbw.iterations), error,
          formatted("%.3g", bbw.weights.minCoeff()),
          formatted("%.1e", (bbw.weights.rowwise().sum().array() - 1).abs().maxCoeff()),
          formatMs(frameMs)};
}

int run(const SkinningOptions& options) {
  std::cout << "deform-skinning-bench: bounded biharmonic weights and LBS on the bar [0,4]×[0,1]\n"
            << machineDescription() << "\n";
  Table table({"vertices", "handles", "placement", "BBW ms", "unconstrained ms",
               "BBW / unconstrained", "BBW 1-thread ms", "1 thread / BBW", "KKT tolerance",
               "KKT residual", "QP passes", "max error", "min w", "max abs(Σw − 1)",
               "LBS frame ms"});
  for (int ny : options.sizes) {
    const Mesh2 bar = makeBar(ny);
    for (int count : options.handleCounts)
      for (const std::string& placement : options.placements) {
        std::fprintf(stderr, "bar ny=%d, %d handles, %s...\n", ny, count, placement.c_str());
        table.addRow(measureRow(options, bar, placement, count));
      }
  }
  std::cout << table.toMarkdown()
            << "\nBBW: one run (factorization, warm starts and the bounded solves, both cores); "
               "unconstrained: the same Q factored and solved once per handle, no bounds; "
               "BBW 1-thread: the same with one thread solving the handles (— with --no-serial); "
               "max error: largest difference from the weights solved to a KKT residual of 1e-9 "
               "(--exact); "
               "LBS frame: median over repeats of one blend of all vertices.\n";
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-skinning-bench", kUsage,
                   [&] { return run(parseArguments(argc, argv)); });
}

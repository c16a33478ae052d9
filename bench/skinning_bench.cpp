/// deform-skinning-bench: bounded biharmonic weights and linear blend
/// skinning on the bench bars. Per bar size and handle count it measures the
/// weight computation (with its KKT residual and QP passes)
/// against the unconstrained biharmonic solve of the same handles (one
/// factorization, one solve per handle) and against itself on one thread,
/// measured in the same run, and the per-frame blend time; it prints one
/// markdown table.
///
///   deform-skinning-bench [--sizes 16,50] [--handles 4,16] [--repeats 3]
///
/// Handles are points along the bar's midline: the vertices nearest
/// (4i/(H−1), ½), i = 0 … H−1.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdio>
#include <iostream>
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
    "usage: deform-skinning-bench [--sizes 16,50] [--handles 4,16] [--repeats N] [--exact]\n"
    "  --sizes LIST    bar rows ny (976, 9,850, 99,382 vertices for 16, 50, 158); default 16,50\n"
    "  --handles LIST  point handles along the midline; default 4,16\n"
    "  --repeats N     repeats of the blend timing (the weights are computed once); default 3\n"
    "  --exact         also solve each QP to a KKT residual of 1e-9 and print the largest\n"
    "                  difference of the weights from those (slow: a few times the BBW time)\n";

/// One number in a printf format, e.g. formatted("%.1e", 3.2e-6).
std::string formatted(const char* format, double value) {
  char text[32];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

std::vector<Handle> midlineHandles(const Mesh2& bar, int count) {
  Mesh2 mesh = bar;
  const MeshReport report = validateMesh(mesh);
  std::vector<HandleSpec> specs(count);
  for (int i = 0; i < count; ++i) specs[i].point = Eigen::Vector2d(4.0 * i / (count - 1), 0.5);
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
  int repeats = 3;
  bool exact = false;
};

SkinningOptions parseArguments(int argc, char** argv) {
  SkinningOptions options;
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2), listFlag("--handles", options.handleCounts, 2),
              positiveFlag("--repeats", options.repeats), switchFlag("--exact", options.exact)});
  return options;
}

int run(const SkinningOptions& options) {
  std::cout << "deform-skinning-bench: bounded biharmonic weights and LBS on the bar [0,4]×[0,1]\n"
            << machineDescription() << "\n";
  Table table({"vertices", "handles", "BBW ms", "unconstrained ms", "BBW / unconstrained",
               "BBW 1-thread ms", "1 thread / BBW", "KKT tolerance", "KKT residual", "QP passes",
               "max error", "min w", "max abs(Σw − 1)", "LBS frame ms"});
  for (int ny : options.sizes) {
    const Mesh2 bar = makeBar(ny);
    for (int count : options.handleCounts) {
      std::fprintf(stderr, "bar ny=%d, %d handles...\n", ny, count);
      const std::vector<Handle> handles = midlineHandles(bar, count);
      const double floorMs = unconstrainedMs(bar, handles);
      const BbwResult bbw = boundedBiharmonicWeights(bar, handles);
      BbwOptions oneThread;
      oneThread.threads = 1;
      const double serialMs = boundedBiharmonicWeights(bar, handles, oneThread).milliseconds;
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
      table.addRow({formatCount(bar.vertexCount()), std::to_string(count),
                    formatMs(bbw.milliseconds), formatMs(floorMs),
                    formatRatio(bbw.milliseconds / floorMs), formatMs(serialMs),
                    formatRatio(serialMs / bbw.milliseconds), formatted("%.0e", bbw.tolerance),
                    formatted("%.1e", bbw.kktResidual), formatCount(bbw.iterations), error,
                    formatted("%.3g", bbw.weights.minCoeff()),
                    formatted("%.1e", (bbw.weights.rowwise().sum().array() - 1).abs().maxCoeff()),
                    formatMs(frameMs)});
    }
  }
  std::cout << table.toMarkdown()
            << "\nBBW: one run (factorization, warm starts and the bounded solves, both cores); "
               "unconstrained: the same Q factored and solved once per handle, no bounds; "
               "BBW 1-thread: the same with one thread solving the handles; "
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

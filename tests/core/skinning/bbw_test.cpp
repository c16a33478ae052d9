#include <catch2/catch.hpp>
#include <cstdio>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "core/skinning/bbw.h"
#include "core/skinning/handles.h"

using namespace deform;

namespace {

constexpr double kPartitionTolerance = 1e-9;

HandleSpec point(double x, double y) {
  HandleSpec h;
  h.point = Eigen::Vector2d(x, y);
  return h;
}

/// A horseshoe: a square of 0.1 cells with a notch cut down from the top,
/// leaving two legs whose tips are 0.8 apart across the gap but about 6
/// apart along the body.
Mesh2 horseshoe() {
  const Mesh2 grid = makeGrid(31, 31, 0, 0, 3, 3);
  std::vector<int> keep;
  for (int t = 0; t < grid.triangleCount(); ++t) {
    const Eigen::Vector2d c = (grid.vertices.row(grid.triangles(t, 0)) + grid.vertices.row(grid.triangles(t, 1)) +
                               grid.vertices.row(grid.triangles(t, 2))) / 3.0;
    if (!(c.x() > 1.1 && c.x() < 1.9 && c.y() > 0.8)) keep.push_back(t);
  }
  Mesh2 m;
  m.vertices = grid.vertices;
  m.triangles.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (size_t i = 0; i < keep.size(); ++i) m.triangles.row(i) = grid.triangles.row(keep[i]);
  return m;
}

int nearestVertex(const Mesh2& m, const Eigen::Vector2d& p) {
  int best = 0;
  for (int v = 1; v < m.vertexCount(); ++v)
    if ((m.vertices.row(v).transpose() - p).norm() < (m.vertices.row(best).transpose() - p).norm()) best = v;
  return best;
}

}  // namespace

TEST_CASE("Bounded biharmonic weights are bounded, a partition of unity, and exact on their handles", "[bbw]") {
  Mesh2 bar = makeBar(11);
  const MeshReport report = validateMesh(bar);
  const auto handles = resolveHandles(bar, report, {point(0, 0.5), point(4.0 / 3, 0.5), point(8.0 / 3, 0.5), point(4, 0.5)});
  const BbwResult r = boundedBiharmonicWeights(bar, handles);
  const Eigen::MatrixXd& W = r.weights;
  REQUIRE(W.rows() == bar.vertexCount());
  REQUIRE(W.cols() == 4);
  CHECK(W.minCoeff() >= 0);
  CHECK(W.maxCoeff() <= 1);
  CHECK((W.rowwise().sum().array() - 1).abs().maxCoeff() <= kPartitionTolerance);
  for (int j = 0; j < 4; ++j)
    for (int v : handles[j].vertices)
      for (int k = 0; k < 4; ++k) CHECK(W(v, k) == (k == j ? 1.0 : 0.0));
  // The bounds are active here: the far handles' weights reach exactly 0.
  CHECK((W.col(0).array() == 0).count() > 0);
  // A small mesh is solved to the default tolerance of 1e-5.
  CHECK(r.tolerance == 1e-5);
  CHECK(r.kktResidual <= r.tolerance);
}

TEST_CASE("Bounded biharmonic weights are smooth: no interior local maximum away from the handles", "[bbw]") {
  Mesh2 m = makeGrid(21, 11, 0, 0, 4, 2);
  const MeshReport report = validateMesh(m);
  const auto handles = resolveHandles(m, report, {point(0.4, 1), point(2, 1), point(3.6, 1)});
  const Eigen::MatrixXd W = boundedBiharmonicWeights(m, handles).weights;
  std::vector<std::vector<int>> neighbours(m.vertexCount());
  for (int t = 0; t < m.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      neighbours[m.triangles(t, k)].push_back(m.triangles(t, (k + 1) % 3));
      neighbours[m.triangles(t, (k + 1) % 3)].push_back(m.triangles(t, k));
    }
  std::vector<char> isHandle(m.vertexCount(), 0);
  for (const auto& h : handles)
    for (int v : h.vertices) isHandle[v] = 1;
  constexpr double kTolerance = 1e-6;
  int maxima = 0;
  for (int j = 0; j < W.cols(); ++j)
    for (int v = 0; v < m.vertexCount(); ++v) {
      if (isHandle[v]) continue;
      bool above = true;
      for (int u : neighbours[v]) above &= W(v, j) > W(u, j) + kTolerance;
      maxima += above;
    }
  CHECK(maxima == 0);
}

TEST_CASE("On a horseshoe, a leg tip's weight does not leak across the gap, unlike inverse-distance weights", "[bbw]") {
  Mesh2 m = horseshoe();
  const MeshReport report = validateMesh(m);
  const Eigen::Vector2d tipA(0.6, 3), tipB(2.4, 3), body(1.5, 0.3);
  const auto handles = resolveHandles(m, report, {point(tipA.x(), tipA.y()), point(body.x(), body.y())});
  const Eigen::MatrixXd W = boundedBiharmonicWeights(m, handles).weights;
  const int b = nearestVertex(m, tipB);
  const double bbw = W(b, 0);
  // Inverse-distance weights (power 2) of the same two handles at tip B.
  const Eigen::Vector2d pb = m.vertices.row(b).transpose();
  const double a = 1 / (pb - handles[0].restFrom).squaredNorm(), c = 1 / (pb - handles[1].restFrom).squaredNorm();
  const double idw = a / (a + c);
  std::printf("horseshoe: tip handle's weight at the other tip: BBW %.4f, inverse distance %.4f\n", bbw, idw);
  CHECK(bbw < 0.01);
  CHECK(idw > 0.3);
}

TEST_CASE("The QP solution satisfies its KKT conditions where bounds are active", "[bbw]") {
  Mesh2 m = makeGrid(25, 9, 0, 0, 6, 2);
  const MeshReport report = validateMesh(m);
  const auto handles = resolveHandles(m, report, {point(0, 1), point(1, 1), point(5, 1), point(6, 1)});
  BbwOptions options;
  options.tolerance = 1e-8;
  const BbwResult r = boundedBiharmonicWeights(m, handles, options);
  std::printf("KKT residual %.3g after %d conjugate-gradient steps\n", r.kktResidual, r.iterations);
  CHECK(r.kktResidual <= options.tolerance);
  CHECK((r.weights.array() == 0).count() > 0);
}

TEST_CASE("Bounded biharmonic weights report their progress and reject bad handles", "[bbw]") {
  Mesh2 m = makeGrid(9, 5, 0, 0, 4, 2);
  const MeshReport report = validateMesh(m);
  const auto handles = resolveHandles(m, report, {point(0, 1), point(4, 1)});
  std::vector<double> progress;
  BbwOptions options;
  options.progress = [&](double p) { progress.push_back(p); };
  boundedBiharmonicWeights(m, handles, options);
  REQUIRE(!progress.empty());
  CHECK(std::is_sorted(progress.begin(), progress.end()));
  CHECK(progress.back() == Approx(1.0));
  CHECK_THROWS_AS(boundedBiharmonicWeights(m, {}), InvalidInput);
  std::vector<Handle> overlapping = {handles[0], handles[0]};
  CHECK_THROWS_AS(boundedBiharmonicWeights(m, overlapping), InvalidInput);
}

TEST_CASE("A weight computation asked to stop throws Cancelled and reports no weights", "[bbw]") {
  Mesh2 m = makeGrid(21, 11, 0, 0, 4, 2);
  const MeshReport report = validateMesh(m);
  const auto handles = resolveHandles(m, report, {point(0, 1), point(4, 1)});
  BbwOptions options;
  options.cancelled = [] { return true; };
  CHECK_THROWS_AS(boundedBiharmonicWeights(m, handles, options), Cancelled);
  options.cancelled = [] { return false; };
  CHECK(boundedBiharmonicWeights(m, handles, options).converged);
}

TEST_CASE("Weights at the default tolerance are within 1e-3 of the exact QP optimum, coarse start or not",
          "[bbw]") {
  // 4,522, 9,850 and 25,360 vertices: enough free ones for the solve to start
  // from a coarser copy; on the last the default tolerance is below 1e-5.
  for (const int ny : {16, 34, 50, 80}) {
    Mesh2 bar = makeBar(ny);
    const MeshReport report = validateMesh(bar);
    const std::vector<Handle> handles = resolveHandles(
        bar, report, {point(0, 0.5), point(4.0 / 3, 0.5), point(8.0 / 3, 0.5), point(4, 0.5)});
    BbwOptions exact;
    exact.tolerance = 1e-9;
    const BbwResult reference = boundedBiharmonicWeights(bar, handles, exact);
    REQUIRE(reference.converged);
    const BbwResult result = boundedBiharmonicWeights(bar, handles);
    CHECK(result.converged);
    const int free = bar.vertexCount() - 4;
    CHECK(result.tolerance == Approx(free > 20000 ? 1e-5 * 20000 / free : 1e-5).epsilon(1e-12));
    const double error = (result.weights - reference.weights).cwiseAbs().maxCoeff();
    INFO(bar.vertexCount() << " vertices: max weight error " << error << ", "
                           << result.iterations << " passes against " << reference.iterations);
    CHECK(error <= 1e-3);
    CHECK(result.weights.minCoeff() >= 0);
    CHECK(result.weights.maxCoeff() <= 1);
    CHECK((result.weights.rowwise().sum().array() - 1).abs().maxCoeff() <= kPartitionTolerance);
  }
}

TEST_CASE("Unevenly placed handles converge within a pass budget to the exact QP optimum",
          "[bbw]") {
  // Handles near the bar's ends with uneven gaps between them, and handles
  // scattered off the midline (the skinning benchmark's "hard" and "random"
  // placements). Started from normalised coarse weights, both solves had
  // stopped with KKT residuals 10 and 22 times their tolerance.
  // Passes are summed over the 4 handles. The solves take 8 and 12. With
  // the prediction alone, without the correction on the rims' band, they
  // took 20 and 29 (a bound set's rim then moves about a ring per pass);
  // from a coarse copy that is not made Delaunay, 10 and 18.
  struct Placement {
    int ny;
    std::vector<HandleSpec> handles;
    int passBudget;
  };
  const std::vector<Placement> placements = {
      {50, {point(0.05, 0.5), point(1, 0.5), point(2, 0.5), point(3.95, 0.5)}, 12},
      {34,
       {point(1.9710, 0.5793), point(0.8246, 0.2787), point(3.8919, 0.2059), point(3.0735, 0.8706)},
       16}};
  constexpr double kWeightTolerance = 1e-3;
  for (const Placement& placement : placements) {
    Mesh2 bar = makeBar(placement.ny);
    const MeshReport report = validateMesh(bar);
    const std::vector<Handle> handles = resolveHandles(bar, report, placement.handles);
    BbwOptions exact;
    exact.tolerance = 1e-9;
    exact.maxIterations = 1000;
    const BbwResult reference = boundedBiharmonicWeights(bar, handles, exact);
    REQUIRE(reference.converged);
    const BbwResult result = boundedBiharmonicWeights(bar, handles);
    const double error = (result.weights - reference.weights).cwiseAbs().maxCoeff();
    INFO(bar.vertexCount() << " vertices: KKT residual " << result.kktResidual << " after "
                           << result.iterations << " passes, max weight error " << error);
    CHECK(result.converged);
    CHECK(result.kktResidual <= result.tolerance);
    CHECK(result.iterations <= placement.passBudget);
    CHECK(error <= kWeightTolerance);
    CHECK(result.weights.minCoeff() >= 0);
    CHECK(result.weights.maxCoeff() <= 1);
    CHECK((result.weights.rowwise().sum().array() - 1).abs().maxCoeff() <= kPartitionTolerance);
  }
}

TEST_CASE("One thread computes the same weights as two, from the same passes", "[bbw]") {
  // 4,522 vertices: the coarse start runs too, with the same thread count.
  Mesh2 bar = makeBar(34);
  const MeshReport report = validateMesh(bar);
  const std::vector<Handle> handles = resolveHandles(
      bar, report, {point(0, 0.5), point(4.0 / 3, 0.5), point(8.0 / 3, 0.5), point(4, 0.5)});
  BbwOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const BbwResult serial = boundedBiharmonicWeights(bar, handles, one);
  const BbwResult parallel = boundedBiharmonicWeights(bar, handles, two);
  CHECK(serial.converged);
  CHECK(serial.iterations == parallel.iterations);
  CHECK((serial.weights - parallel.weights).cwiseAbs().maxCoeff() <= 1e-12);
  CHECK(serial.kktResidual == Approx(parallel.kktResidual).margin(1e-12));
}

TEST_CASE("A solve that cannot reach its tolerance stops and says so", "[bbw]") {
  // 1e-30 is below what rounding allows: the solver must stop by itself,
  // report that it did not converge, and still give bounded weights.
  Mesh2 bar = makeBar(16);
  const MeshReport report = validateMesh(bar);
  const std::vector<Handle> handles = resolveHandles(
      bar, report, {point(0, 0.5), point(4.0 / 3, 0.5), point(8.0 / 3, 0.5), point(4, 0.5)});
  BbwOptions unreachable;
  unreachable.tolerance = 1e-30;
  const BbwResult r = boundedBiharmonicWeights(bar, handles, unreachable);
  CHECK_FALSE(r.converged);
  CHECK(r.kktResidual > unreachable.tolerance);
  CHECK(r.iterations < 4 * unreachable.maxIterations);
  CHECK(r.weights.minCoeff() >= 0);
  CHECK(r.weights.maxCoeff() <= 1);
  // Stopping short of an unreachable tolerance, it is still at the optimum to rounding.
  CHECK(r.kktResidual <= 1e-12);
}

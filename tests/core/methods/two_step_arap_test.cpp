#include "core/methods/two_step_arap.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <thread>
#include <utility>
#include <vector>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"
#include "core/methods/baselines.h"
#include "core/methods/mls.h"
#include "tests/core/test_support.h"

using namespace deform;
using test::barProblem;
using test::rigidMotion;

namespace {

/// Exact reproduction, relative to the mesh's bounding diagonal.
constexpr double kExactTolerance = 1e-9;

Eigen::MatrixX2d restOf(const Mesh2& mesh, const std::vector<int>& pins) {
  Eigen::MatrixX2d out(pins.size(), 2);
  for (size_t p = 0; p < pins.size(); ++p) out.row(p) = mesh.vertices.row(pins[p]);
  return out;
}

double maxDifference(const Eigen::MatrixX2d& a, const Eigen::MatrixX2d& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

/// p scaled by `scale` and rotated by `angle` about `centre`, then shifted.
Eigen::MatrixX2d similarityMotion(const Eigen::MatrixX2d& p, double scale, double angle,
                                  const Eigen::Vector2d& centre, const Eigen::Vector2d& shift) {
  Eigen::MatrixX2d scaled = (p.rowwise() - centre.transpose()) * scale;
  scaled.rowwise() += centre.transpose();
  return rigidMotion(scaled, angle, centre, shift);
}

/// Mean over the bar's rows of the row's polyline length in `pose`, divided
/// by its rest length: 1 when the bar keeps its length.
double barLengthRatio(const Mesh2& bar, const Eigen::MatrixX2d& pose, int ny) {
  const int nx = 4 * (ny - 1) + 1;
  double ratio = 0;
  for (int j = 0; j < ny; ++j) {
    double length = 0, restLength = 0;
    for (int i = 0; i + 1 < nx; ++i) {
      length += (pose.row(j * nx + i + 1) - pose.row(j * nx + i)).norm();
      restLength += (bar.vertices.row(j * nx + i + 1) - bar.vertices.row(j * nx + i)).norm();
    }
    ratio += length / restLength;
  }
  return ratio / ny;
}

/// Smallest and largest ratio of deformed to rest edge length.
std::pair<double, double> edgeRatioRange(const Mesh2& mesh, const Eigen::MatrixX2d& pose) {
  double lo = INFINITY, hi = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int i = mesh.triangles(t, k), j = mesh.triangles(t, (k + 1) % 3);
      const double ratio =
          (pose.row(i) - pose.row(j)).norm() / (mesh.vertices.row(i) - mesh.vertices.row(j)).norm();
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
  return {lo, hi};
}

/// Several meshes into one, vertices and triangles in order.
Mesh2 concatenate(const std::vector<Mesh2>& parts) {
  Mesh2 mesh;
  int nv = 0, nt = 0;
  for (const Mesh2& m : parts) {
    nv += m.vertexCount();
    nt += m.triangleCount();
  }
  mesh.vertices.resize(nv, 2);
  mesh.triangles.resize(nt, 3);
  int ov = 0, ot = 0;
  for (const Mesh2& m : parts) {
    mesh.vertices.middleRows(ov, m.vertexCount()) = m.vertices;
    mesh.triangles.middleRows(ot, m.triangleCount()) = m.triangles.array() + ov;
    ov += m.vertexCount();
    ot += m.triangleCount();
  }
  return mesh;
}

/// Two grids [0,2]×[0,2] and [2,4]×[2,4] sharing only the corner (2, 2): a
/// bow-tie joint. Returns the mesh; the joint is vertex `joint`.
Mesh2 bowTie(int& joint, int& secondStart) {
  const Mesh2 a = makeGrid(3, 3, 0, 0, 2, 2), b = makeGrid(3, 3, 2, 2, 4, 4);
  Mesh2 mesh = concatenate({a, b});
  // Merge b's corner 0 (at (2, 2)) into a's corner 8 and drop it.
  const int merged = a.vertexCount();
  joint = 8;
  secondStart = a.vertexCount();
  for (int t = a.triangleCount(); t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      int& v = mesh.triangles(t, k);
      if (v == merged)
        v = joint;
      else if (v > merged)
        --v;
    }
  Eigen::MatrixX2d vertices(mesh.vertexCount() - 1, 2);
  vertices << mesh.vertices.topRows(merged),
      mesh.vertices.bottomRows(mesh.vertexCount() - merged - 1);
  mesh.vertices = vertices;
  return mesh;
}

}  // namespace

TEST_CASE("Two-step ARAP reproduces a rigid motion of all pins exactly, for several pin layouts",
          "[two-step]") {
  struct Layout {
    const char* name;
    Mesh2 mesh;
    std::vector<int> pins;
  };
  const Mesh2 bar = makeBar(6);  // 21×6 vertices
  const Mesh2 grid = makeGrid(9, 5, -3, 1, 5, 4);
  std::vector<Layout> layouts = {
      {"bar, two ends of one edge", bar, {0, 1}},
      {"bar, left and right columns", bar, {0, 21, 42, 63, 84, 105, 20, 41, 62, 83, 104, 125}},
      {"bar, scattered", bar, {0, 20, 105, 125, 60}},
      {"grid, opposite corners", grid, {0, 44}},
      {"grid, one interior vertex and a corner", grid, {22, 8}},
  };
  const double angle = GENERATE(0.4, 2.9, -1.3);
  const Eigen::Vector2d centre(1, 0.5), shift(3, -2);
  const TwoStepWeights weights = GENERATE(TwoStepWeights::Cotangent, TwoStepWeights::Uniform);
  TwoStepArapOptions options;
  options.fittingWeights = weights;
  for (const Layout& layout : layouts) {
    INFO(layout.name << ", angle " << angle << ", weights " << static_cast<int>(weights));
    const TwoStepArapDeformer deformer(layout.mesh, layout.pins, options);
    const Eigen::MatrixX2d targets =
        rigidMotion(restOf(layout.mesh, layout.pins), angle, centre, shift);
    const Eigen::MatrixX2d expected = rigidMotion(layout.mesh.vertices, angle, centre, shift);
    const double tolerance = kExactTolerance * boundingDiagonal(layout.mesh);
    const Eigen::MatrixX2d first = deformer.similarityStep(targets);
    CHECK(maxDifference(first, expected) <= tolerance);
    const Eigen::MatrixX2d result = deformer.solve(targets);
    CHECK(maxDifference(result, expected) <= tolerance);
    for (size_t p = 0; p < layout.pins.size(); ++p)
      CHECK(result.row(layout.pins[p]) == targets.row(p));
  }
}

TEST_CASE("Step 1 reproduces a similarity of the pins exactly and step 2 takes the scale back out",
          "[two-step]") {
  const Mesh2 mesh = makeGrid(11, 6, 0, 0, 5, 2.5);
  const std::vector<int> pins = {0, 10, 60, 65};
  const TwoStepArapDeformer deformer(mesh, pins);
  const Eigen::Vector2d centre(2.5, 1.25), shift(-1, 4);
  const Eigen::MatrixX2d targets = similarityMotion(restOf(mesh, pins), 1.5, 0.7, centre, shift);
  const Eigen::MatrixX2d first = deformer.similarityStep(targets);
  CHECK(maxDifference(first, similarityMotion(mesh.vertices, 1.5, 0.7, centre, shift)) <=
        kExactTolerance * boundingDiagonal(mesh));
  CHECK(deformer.similarityEnergy(first) <= 1e-20);
  CHECK(deformer.similarityEnergy(mesh.vertices) <= 1e-20);
  // The pins force a 1.5× spread; step 2 keeps the triangles nearer their rest size.
  const Eigen::MatrixX2d second = deformer.solve(targets);
  const auto [lo, hi] = edgeRatioRange(mesh, second);
  CHECK(lo < 1.45);
  CHECK(hi > lo);
  CHECK(deformer.similarityEnergy(second) > 1e-6);
  for (size_t p = 0; p < pins.size(); ++p) CHECK(second.row(pins[p]) == targets.row(p));
}

TEST_CASE("Step 1 minimises its energy: perturbing the free vertices only raises it",
          "[two-step]") {
  const auto problem = barProblem(6);
  const TwoStepArapDeformer deformer(problem.mesh, problem.pins);
  const Eigen::MatrixX2d first = deformer.similarityStep(problem.targets);
  const double E = deformer.similarityEnergy(first);
  std::vector<char> pinned(problem.mesh.vertexCount(), 0);
  for (int v : problem.pins) pinned[v] = 1;
  for (int v : {30, 47, 71, 88}) {
    REQUIRE(!pinned[v]);
    for (const Eigen::RowVector2d& step :
         {Eigen::RowVector2d(1e-4, 0), Eigen::RowVector2d(0, -1e-4)}) {
      Eigen::MatrixX2d moved = first;
      moved.row(v) += step;
      CHECK(deformer.similarityEnergy(moved) > E);
    }
  }
}

namespace {

struct BarReport {
  int inverted;
  double length, firstLength, arapEnergy;
  std::pair<double, double> edgeRatio;
};

/// Solves the bar problem and prints what it did.
BarReport reportBar(int ny, TwoStepWeights weights) {
  const auto problem = barProblem(ny);
  TwoStepArapOptions options;
  options.fittingWeights = weights;
  const TwoStepArapDeformer deformer(problem.mesh, problem.pins, options);
  const Eigen::MatrixX2d result = deformer.solve(problem.targets);
  for (size_t p = 0; p < problem.pins.size(); ++p)
    CHECK(result.row(problem.pins[p]) == problem.targets.row(p));
  BarReport r;
  r.inverted = test::invertedTriangles(problem.mesh, result);
  r.length = barLengthRatio(problem.mesh, result, ny);
  r.firstLength = barLengthRatio(problem.mesh, deformer.similarityStep(problem.targets), ny);
  r.edgeRatio = edgeRatioRange(problem.mesh, result);
  r.arapEnergy = ArapDeformer(problem.mesh, problem.pins).energy(result);
  std::printf(
      "two-step bar %d vertices, %s weights: %d inverted, ARAP energy %.4f, length ratio %.3f "
      "(step 1: %.3f), edge ratio in [%.3f, %.3f], precompute %.1f ms (%s)\n",
      problem.mesh.vertexCount(), weights == TwoStepWeights::Uniform ? "uniform" : "cotangent",
      r.inverted, r.arapEnergy, r.length, r.firstLength, r.edgeRatio.first, r.edgeRatio.second,
      deformer.precomputeMs(), deformer.solverName().c_str());
  return r;
}

}  // namespace

TEST_CASE("Two-step ARAP bends the 976-vertex bar a quarter turn without inverting a triangle",
          "[two-step]") {
  const BarReport r = reportBar(16, TwoStepArapOptions{}.fittingWeights);
  CHECK(r.inverted == 0);
  // The pinned ends are 4 apart along a quarter turn, so some stretch is forced.
  CHECK(r.length > 0.95);
  CHECK(r.length < 1.3);
  // The paper's uniform weights invert a couple of triangles inside the bend.
  const BarReport uniform = reportBar(16, TwoStepWeights::Uniform);
  CHECK(uniform.arapEnergy > r.arapEnergy);
  CHECK(uniform.inverted <= 2);
}

TEST_CASE("On the 9,850-vertex bar two-step ARAP inverts at most the one triangle step 1 collapses",
          "[two-step]") {
  const BarReport r = reportBar(50, TwoStepArapOptions{}.fittingWeights);
  CHECK(r.inverted <= 1);
  CHECK(r.length > 0.95);
  CHECK(r.length < 1.3);
  const BarReport uniform = reportBar(50, TwoStepWeights::Uniform);
  CHECK(uniform.arapEnergy > r.arapEnergy);
  CHECK(uniform.inverted <= 10);
}

TEST_CASE("Two-step ARAP is close to converged iterative ARAP on the bar, unlike the baselines",
          "[two-step][baselines]") {
  const int ny = 16;
  const auto problem = barProblem(ny);
  const TwoStepArapDeformer twoStep(problem.mesh, problem.pins);
  const ArapDeformer arap(problem.mesh, problem.pins);
  ArapSolveOptions options;
  options.maxIterations = 300;
  options.tolerance = 0;
  const ArapResult converged = arap.solve(problem.targets, options);
  const Eigen::MatrixX2d result = twoStep.solve(problem.targets);
  const Eigen::MatrixX2d pinRest = restOf(problem.mesh, problem.pins);
  const Eigen::MatrixX2d affine =
      AffineInterpolant(pinRest, problem.mesh.vertices).solve(problem.targets);
  const Eigen::MatrixX2d spline =
      ThinPlateSpline(pinRest, problem.mesh.vertices).solve(problem.targets);
  const double eArap = converged.energy.back(), eTwoStep = arap.energy(result);
  const double eAffine = arap.energy(affine), eSpline = arap.energy(spline);
  std::printf(
      "bar %d vertices, ARAP energy / length ratio / inverted: iterative %.4f / %.3f / %d, "
      "two-step %.4f / %.3f / %d, thin-plate %.4f / %.3f / %d, affine %.4f / %.3f / %d\n",
      problem.mesh.vertexCount(), eArap, barLengthRatio(problem.mesh, converged.vertices, ny),
      test::invertedTriangles(problem.mesh, converged.vertices), eTwoStep,
      barLengthRatio(problem.mesh, result, ny), test::invertedTriangles(problem.mesh, result),
      eSpline, barLengthRatio(problem.mesh, spline, ny),
      test::invertedTriangles(problem.mesh, spline), eAffine,
      barLengthRatio(problem.mesh, affine, ny), test::invertedTriangles(problem.mesh, affine));
  CHECK(eTwoStep >= eArap * (1 - 1e-9));
  CHECK(eTwoStep < 3 * eArap);
  CHECK(eSpline > eTwoStep);
  CHECK(eAffine > eTwoStep);
}

TEST_CASE("Two-step ARAP keeps components without pins at rest and translates one-pin components",
          "[two-step]") {
  const Mesh2 a = makeGrid(5, 3, 0, 0, 4, 2), b = makeGrid(4, 3, 6, 0, 9, 2),
              c = makeGrid(3, 3, 0, 5, 2, 7);
  Mesh2 mesh = concatenate({a, b, c});
  // One unreferenced vertex at the end, pinned: it goes to its target.
  mesh.vertices.conservativeResize(mesh.vertexCount() + 1, 2);
  mesh.vertices.bottomRows(1) << 20, 20;
  const int ob = a.vertexCount(), oc = ob + b.vertexCount(), loose = mesh.vertexCount() - 1;
  // Two pins on a (solved), one on b (translated), none on c (held).
  const std::vector<int> pins = {0, 14, ob + 5, loose};
  const TwoStepArapDeformer deformer(mesh, pins);
  CHECK(deformer.freeCount() == a.vertexCount() - 2);
  Eigen::MatrixX2d targets = restOf(mesh, pins);
  targets.row(1) += Eigen::RowVector2d(0.5, 1.0);
  targets.row(2) += Eigen::RowVector2d(-2.0, 3.0);
  targets.row(3) += Eigen::RowVector2d(1.0, 1.0);
  const Eigen::MatrixX2d r = deformer.solve(targets);
  const Eigen::MatrixX2d movedB =
      mesh.vertices.middleRows(ob, b.vertexCount()).rowwise() + Eigen::RowVector2d(-2.0, 3.0);
  CHECK(maxDifference(r.middleRows(ob, b.vertexCount()), movedB) == 0);
  CHECK(r.middleRows(oc, c.vertexCount()) == mesh.vertices.middleRows(oc, c.vertexCount()));
  CHECK(r.row(loose) == targets.row(3));
  CHECK((r.topRows(a.vertexCount()) - mesh.vertices.topRows(a.vertexCount())).norm() > 0.1);
  for (size_t p = 0; p < pins.size(); ++p) CHECK(r.row(pins[p]) == targets.row(p));
  CHECK(deformer.similarityStep(targets).middleRows(oc, c.vertexCount()) ==
        mesh.vertices.middleRows(oc, c.vertexCount()));
}

TEST_CASE("Two-step ARAP carries a piece hanging from a bow-tie joint along", "[two-step]") {
  int joint = 0, second = 0;
  const Mesh2 mesh = bowTie(joint, second);
  // Both pins in the first piece: without the joint term step 1 would leave
  // the second piece free to turn and scale about the joint.
  const std::vector<int> pins = {0, 2};
  const TwoStepArapDeformer deformer(mesh, pins);
  CHECK(deformer.jointCount() == 1);
  const Eigen::Vector2d centre(2, 2), shift(1, 1);
  const Eigen::MatrixX2d targets = rigidMotion(restOf(mesh, pins), 1.1, centre, shift);
  CHECK(maxDifference(deformer.solve(targets), rigidMotion(mesh.vertices, 1.1, centre, shift)) <=
        kExactTolerance * boundingDiagonal(mesh));
  // A non-rigid drag: the hanging piece stays a rigid-ish copy of itself.
  Eigen::MatrixX2d stretched = restOf(mesh, pins);
  stretched.row(1) += Eigen::RowVector2d(0.5, 0);
  const Eigen::MatrixX2d r = deformer.solve(stretched);
  REQUIRE(r.allFinite());
  CHECK(test::invertedTriangles(mesh, r) == 0);
  const Eigen::RowVector2d diagonal = r.row(mesh.vertexCount() - 1) - r.row(joint);
  CHECK(diagonal.norm() == Approx(std::sqrt(8.0)).epsilon(0.2));
}

TEST_CASE("Two-step ARAP solves concurrently from several threads with identical results",
          "[two-step]") {
  const auto problem = barProblem(12);
  const TwoStepArapDeformer deformer(problem.mesh, problem.pins);
  const Eigen::MatrixX2d reference = deformer.solve(problem.targets);
  std::vector<Eigen::MatrixX2d> results(4);
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = deformer.solve(problem.targets); });
  for (auto& t : threads) t.join();
  for (const auto& r : results) CHECK(r == reference);
  // Turning pins build their step-1 rows on first use, once, whichever thread asks.
  const TwoStepArapDeformer turning(problem.mesh, problem.pins);
  std::vector<double> angles(problem.pins.size(), std::nan(""));
  angles.front() = 0.5;
  angles.back() = -0.5;
  threads.clear();
  for (auto& r : results) threads.emplace_back([&] { r = turning.solveTurning(problem.targets, angles); });
  for (auto& t : threads) t.join();
  const Eigen::MatrixX2d turned = turning.solveTurning(problem.targets, angles);
  CHECK((turned - reference).cwiseAbs().maxCoeff() > 1e-3);
  for (const auto& r : results) CHECK(r == turned);
}

TEST_CASE("Two-step ARAP rejects bad meshes, pins and targets, naming them", "[two-step]") {
  const Mesh2 mesh = makeGrid(4, 4, 0, 0, 3, 3);
  const auto location = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const InvalidInput& e) {
      return e.location();
    }
    return "(no exception)";
  };
  Mesh2 broken = mesh;
  broken.triangles(3, 1) = 99;
  CHECK(location([&] { TwoStepArapDeformer(broken, {0, 15}); }) == "triangles/3/1");
  CHECK(location([&] { TwoStepArapDeformer(mesh, {0, 99}); }) == "1");
  CHECK(location([&] { TwoStepArapDeformer(mesh, {0, -1}); }) == "1");
  CHECK(location([&] { TwoStepArapDeformer(mesh, {3, 5, 3}); }) == "2");

  const TwoStepArapDeformer deformer(mesh, {0, 15});
  CHECK(location([&] { deformer.solve(Eigen::MatrixX2d::Zero(3, 2)); }) == "targets");
  CHECK(location([&] { deformer.similarityStep(Eigen::MatrixX2d::Zero(1, 2)); }) == "targets");
  Eigen::MatrixX2d nan = Eigen::MatrixX2d::Zero(2, 2);
  nan(1, 0) = std::nan("");
  CHECK(location([&] { deformer.solve(nan); }) == "targets/1");
  CHECK(location([&] { deformer.similarityEnergy(Eigen::MatrixX2d::Zero(3, 2)); }) == "pose");

  // A ring cut open at angle 0: the two seam columns share rest positions but
  // not vertices. Pinning only the two copies of one point leaves the ring's
  // rotation about it free.
  const int segments = 12;
  Mesh2 ring;
  ring.vertices.resize(2 * (segments + 1), 2);
  for (int s = 0; s <= segments; ++s) {
    const double a = 2 * M_PI * s / segments;
    ring.vertices.row(2 * s) << std::cos(a), std::sin(a);
    ring.vertices.row(2 * s + 1) << 2 * std::cos(a), 2 * std::sin(a);
  }
  ring.triangles.resize(2 * segments, 3);
  for (int s = 0; s < segments; ++s) {
    ring.triangles.row(2 * s) << 2 * s, 2 * s + 2, 2 * s + 3;
    ring.triangles.row(2 * s + 1) << 2 * s, 2 * s + 3, 2 * s + 1;
  }
  CHECK(location([&] { TwoStepArapDeformer(ring, {0, 2 * segments}); }) == "1");
  CHECK_NOTHROW(TwoStepArapDeformer(ring, {0, 2 * segments, 7}));
}

TEST_CASE("every pin method reproduces a rigid motion of its pins through PinDeformer",
          "[two-step-arap][pin-deformer]") {
  const auto problem = barProblem(4);
  const Eigen::MatrixX2d pinRest = restOf(problem.mesh, problem.pins);
  const Eigen::Vector2d centre(0.5, 0.25), shift(3, -2);
  const double angle = 0.7;
  const Eigen::MatrixX2d expected = rigidMotion(problem.mesh.vertices, angle, centre, shift);
  const Eigen::MatrixX2d targets = rigidMotion(pinRest, angle, centre, shift);
  const ArapDeformer arap(problem.mesh, problem.pins);
  const TwoStepArapDeformer twoStep(problem.mesh, problem.pins);
  const MlsDeformer mls(pinRest, problem.mesh.vertices);
  const AffineInterpolant affine(pinRest, problem.mesh.vertices);
  const ThinPlateSpline spline(pinRest, problem.mesh.vertices);
  const std::vector<std::pair<const char*, const PinDeformer*>> methods = {
      {"arap", &arap}, {"two-step", &twoStep}, {"mls", &mls}, {"affine", &affine}, {"tps", &spline},
  };
  const double scale = problem.mesh.vertices.cwiseAbs().maxCoeff();
  for (const auto& [name, method] : methods) {
    INFO(name);
    CHECK(maxDifference(method->solve(targets), expected) <= 1e-6 * scale);
  }
}

TEST_CASE("ARAP's one-argument solve is a cold start with the default options",
          "[arap][pin-deformer]") {
  const auto problem = barProblem(4);
  const ArapDeformer arap(problem.mesh, problem.pins);
  const PinDeformer& pinDeformer = arap;
  const double scale = problem.mesh.vertices.cwiseAbs().maxCoeff();
  CHECK(maxDifference(pinDeformer.solve(problem.targets),
                      arap.solve(problem.targets, ArapSolveOptions{}, nullptr).vertices) <=
        kExactTolerance * scale);
}

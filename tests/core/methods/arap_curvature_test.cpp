// The lowest curvature of the ARAP energy at a pose (ArapDeformer::lowestCurvature),
// checked against second differences of the energy itself.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"
#include "tests/core/test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

/// dᵀ·2L·d for a #V×2 direction d that is zero on the known rows.
double metricNorm(const Mesh2& mesh, const Eigen::MatrixX2d& d) {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(mesh);
  return 2 * (d.array() * (L * d).array()).sum();
}

/// The energy's second difference along d at X, (E(X+εd) − 2E(X) + E(X−εd))/ε².
double secondDifference(const ArapDeformer& deformer, const Eigen::MatrixX2d& X,
                        const Eigen::MatrixX2d& d, const std::vector<double>& angles = {}) {
  const double eps = 1e-4;
  const Eigen::MatrixX2d plus = X + eps * d, minus = X - eps * d;
  return (deformer.energy(plus, ArapEnergy::Elements, angles) -
          2 * deformer.energy(X, ArapEnergy::Elements, angles) +
          deformer.energy(minus, ArapEnergy::Elements, angles)) /
         (eps * eps);
}

/// A random direction on the free rows (zero on the pins' vertices).
Eigen::MatrixX2d randomDirection(const Mesh2& mesh, const std::vector<int>& pins, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform(-1, 1);
  Eigen::MatrixX2d d(mesh.vertexCount(), 2);
  for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = uniform(random);
  for (int v : pins) d.row(v).setZero();
  return d;
}

}  // namespace

TEST_CASE("ARAP curvature: at rest it lies above 0 and at most 1", "[arap][curvature]") {
  const BarProblem problem = barProblem(9);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapCurvature curvature = deformer.lowestCurvature(problem.mesh.vertices);
  CHECK(curvature.lowest > 0);
  CHECK(curvature.lowest <= 1 + 1e-12);
  for (int v : problem.pins) CHECK(curvature.direction.row(v).norm() == 0);
  CHECK(curvature.direction.rowwise().norm().maxCoeff() == Approx(1));
}

TEST_CASE("ARAP curvature: its direction's curvature is the energy's second difference",
          "[arap][curvature]") {
  const BarProblem problem = barProblem(9);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const Eigen::MatrixX2d pose = deformer.solve(problem.targets);
  const ArapCurvature curvature = deformer.lowestCurvature(pose, 60);
  REQUIRE(curvature.residual < 1e-6);
  const Eigen::MatrixX2d& d = curvature.direction;
  const double dLd = metricNorm(problem.mesh, d);
  CHECK(secondDifference(deformer, pose, d) == Approx(curvature.lowest * dLd).margin(1e-5 * dLd));
  // No other direction curves less: the Rayleigh quotient of random ones is larger.
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Eigen::MatrixX2d r = randomDirection(problem.mesh, problem.pins, seed);
    CHECK(secondDifference(deformer, pose, r) / metricNorm(problem.mesh, r) >
          curvature.lowest - 1e-6);
  }
}

TEST_CASE("ARAP curvature: negative on a bar squeezed to half its length", "[arap][curvature]") {
  // Squeezed straight, the bar is past buckling: bending it sideways lowers
  // the energy at second order.
  const BarProblem problem = barProblem(9);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  Eigen::MatrixX2d squeezed = problem.mesh.vertices;
  squeezed.col(0) *= 0.5;
  const ArapCurvature curvature = deformer.lowestCurvature(squeezed, 60);
  CHECK(curvature.lowest < -0.01);
  const Eigen::MatrixX2d& d = curvature.direction;
  const double dLd = metricNorm(problem.mesh, d);
  CHECK(secondDifference(deformer, squeezed, d) ==
        Approx(curvature.lowest * dLd).margin(1e-5 * dLd));
  CHECK(secondDifference(deformer, squeezed, d) < 0);
}

TEST_CASE("ARAP curvature: point pins stay put along its direction, turning pins' cells keep "
          "their rotation",
          "[arap][curvature]") {
  const Mesh2 bar = makeBar(9);
  const int nx = 33;
  std::vector<PinSpec> specs(4);
  specs[0].point = Eigen::Vector2d(0.06, 0.2);
  specs[1].point = Eigen::Vector2d(0.06, 0.8);
  specs[2].point = Eigen::Vector2d(3.94, 0.21);
  specs[3].vertex = 8 * nx - 1;
  Mesh2 checked = bar;
  const std::vector<MeshPin> pins = resolvePins(bar, validateMesh(checked), specs);
  const ArapDeformer deformer(bar, pins);
  Eigen::MatrixX2d targets(4, 2);
  for (int p = 0; p < 4; ++p) targets.row(p) = pins[p].rest(bar).transpose();
  targets.bottomRows(2).col(1).array() += 0.8;
  const std::vector<double> angles = {NAN, NAN, 0.6, NAN};
  ArapSolveOptions options;
  options.pinAngles = angles;
  const Eigen::MatrixX2d pose = deformer.solve(targets, options).vertices;

  const ArapCurvature curvature = deformer.lowestCurvature(pose, 60, angles);
  REQUIRE(curvature.residual < 1e-6);
  const Eigen::MatrixX2d& d = curvature.direction;
  for (const MeshPin& pin : pins)
    CHECK((pin.at(bar, pose + d) - pin.at(bar, pose)).norm() < 1e-9);
  const double dLd = metricNorm(bar, d);
  CHECK(secondDifference(deformer, pose, d, angles) ==
        Approx(curvature.lowest * dLd).margin(1e-5 * dLd));
}

TEST_CASE("ARAP curvature: bad input names its field", "[arap][curvature]") {
  const BarProblem problem = barProblem(5);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  try {
    deformer.lowestCurvature(Eigen::MatrixX2d::Zero(3, 2));
    FAIL("a pose of the wrong size was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "pose");
  }
  try {
    deformer.lowestCurvature(problem.mesh.vertices, 0);
    FAIL("0 steps were accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "steps");
  }
}

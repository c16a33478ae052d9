// Point pins held exactly, and turning pins, for ARAP and two-step ARAP.
#include <catch2/catch.hpp>
#include <cmath>

#include "core/base/errors.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"
#include "core/methods/mls.h"
#include "core/methods/two_step_arap.h"
#include "tests/core/test_support.h"

using namespace deform;

namespace {

std::vector<MeshPin> pointPins(const Mesh2& mesh, const std::vector<Eigen::Vector2d>& points) {
  std::vector<PinSpec> specs(points.size());
  for (size_t i = 0; i < points.size(); ++i) specs[i].point = points[i];
  Mesh2 checked = mesh;
  return resolvePins(mesh, validateMesh(checked), specs);
}

/// The largest distance of a pin from its target in pose X.
double pinMiss(const Mesh2& mesh, const std::vector<MeshPin>& pins, const Eigen::MatrixX2d& X,
               const Eigen::MatrixX2d& targets) {
  double worst = 0;
  for (size_t p = 0; p < pins.size(); ++p)
    worst = std::max(worst, (pins[p].at(mesh, X) - targets.row(p).transpose()).norm());
  return worst;
}

bool nonIncreasing(const ArapResult& r) {
  double previous = r.initialEnergy;
  for (double e : r.energy) {
    if (e > previous * (1 + 1e-12) + 1e-300) return false;
    previous = e;
  }
  return true;
}

/// The direction of the bar's left end (vertex 0 to the top-left vertex) in
/// pose X, as an angle from its rest direction (straight up), degrees.
double leftEndTurn(int ny, const Eigen::MatrixX2d& X) {
  const int nx = 4 * (ny - 1) + 1;
  const Eigen::Vector2d d = X.row((ny - 1) * nx) - X.row(0);
  return std::atan2(-d.x(), d.y()) * 180 / M_PI;
}

}  // namespace

TEST_CASE("Point pins resolve to the triangle that holds them", "[pins]") {
  const Mesh2 bar = makeBar(6);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.13, 0.37}, {0.85, 0.27}, {1.0, 0.4}});
  REQUIRE_FALSE(pins[0].isVertex());
  CHECK((pins[0].rest(bar) - Eigen::Vector2d(0.13, 0.37)).norm() < 1e-14);
  CHECK(pins[0].barycentric.minCoeff() >= 0);
  CHECK(std::abs(pins[0].barycentric.sum() - 1) < 1e-14);
  CHECK_FALSE(pins[1].isVertex());
  // (1.0, 0.4) is vertex 2·21 + 5 of the 21-column grid.
  REQUIRE(pins[2].isVertex());
  CHECK(pins[2].vertex == 2 * 21 + 5);
  std::vector<PinSpec> twice(2);
  twice[0].point = twice[1].point = Eigen::Vector2d(0.13, 0.37);
  try {
    Mesh2 checked = bar;
    resolvePins(bar, validateMesh(checked), twice);
    FAIL("the same point pinned twice was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "1");
  }
}

TEST_CASE("ARAP holds point pins exactly, and its energy never rises", "[arap][pins]") {
  const int ny = 6;
  const Mesh2 bar = makeBar(ny);
  // Two points per end, none on a vertex: the ends' components have no vertex pin.
  const std::vector<MeshPin> pins = pointPins(bar, {{0.07, 0.13}, {0.11, 0.81}, {3.93, 0.17}, {3.87, 0.88}});
  for (const MeshPin& pin : pins) REQUIRE_FALSE(pin.isVertex());
  Eigen::MatrixX2d rest(4, 2), targets(4, 2);
  for (int p = 0; p < 4; ++p) rest.row(p) = pins[p].rest(bar).transpose();
  targets = rest;
  targets.bottomRows(2) = test::rigidMotion(rest.bottomRows(2), M_PI / 2, {2, 0.5}, {-1, 1});
  const ArapDeformer deformer(bar, pins);
  CHECK(deformer.freeCount() == bar.vertexCount());
  for (ArapAcceleration acceleration : {ArapAcceleration::Lbfgs, ArapAcceleration::None, ArapAcceleration::Anderson}) {
    ArapSolveOptions options;
    options.acceleration = acceleration;
    options.maxIterations = 60;
    options.tolerance = 1e-9;
    const ArapResult r = deformer.solve(targets, options);
    CHECK(pinMiss(bar, pins, r.vertices, targets) < 1e-9);
    CHECK(nonIncreasing(r));
    // A warm start from that answer towards other targets stays exact.
    Eigen::MatrixX2d next = targets;
    next.row(3) += Eigen::RowVector2d(0.3, -0.2);
    const ArapResult warm = deformer.solve(next, options, &r.vertices);
    CHECK(pinMiss(bar, pins, warm.vertices, next) < 1e-9);
    CHECK(nonIncreasing(warm));
  }
}

TEST_CASE("Point pins moved rigidly move the shape rigidly", "[arap][pins]") {
  const Mesh2 bar = makeBar(6);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.07, 0.13}, {2.02, 0.55}, {3.87, 0.88}});
  Eigen::MatrixX2d rest(3, 2);
  for (int p = 0; p < 3; ++p) rest.row(p) = pins[p].rest(bar).transpose();
  const Eigen::MatrixX2d targets = test::rigidMotion(rest, 0.7, {1, 0}, {3, -2});
  const Eigen::MatrixX2d expected = test::rigidMotion(bar.vertices, 0.7, {1, 0}, {3, -2});
  const ArapDeformer arap(bar, pins);
  CHECK((arap.solve(targets) - expected).cwiseAbs().maxCoeff() < 1e-9);
  const TwoStepArapDeformer twoStep(bar, pins);
  CHECK((twoStep.solve(targets) - expected).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("From a drag's own answer, point and turning pins moved rigidly give the rigid pose exactly",
          "[arap][pins]") {
  const Mesh2 bar = makeBar(6);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.07, 0.13}, {0.11, 0.81}, {3.93, 0.17}, {3.87, 0.88}});
  Eigen::MatrixX2d rest(4, 2);
  for (int p = 0; p < 4; ++p) rest.row(p) = pins[p].rest(bar).transpose();
  Eigen::MatrixX2d bentTargets = rest;
  bentTargets.bottomRows(2) = test::rigidMotion(rest.bottomRows(2), M_PI / 2, {2, 0.5}, {-1, 1});
  const ArapDeformer deformer(bar, pins);
  const double angle = 0.7;
  for (const bool turning : {false, true}) {
    INFO((turning ? "the first and last pins turn with the rigid motion" : "no pin turns"));
    ArapSolveOptions options;
    options.maxIterations = 30;
    if (turning) options.pinAngles = {angle, NAN, NAN, angle};
    const ArapResult bent = deformer.solve(bentTargets, options);
    REQUIRE(bent.warmState);
    // Back to rest: with turning pins, only when they turn back too.
    if (!turning) {
      const ArapResult back = deformer.solve(rest, options, &bent.vertices, bent.warmState.get());
      CHECK((back.vertices - bar.vertices).cwiseAbs().maxCoeff() < 1e-9);
    }
    const Eigen::MatrixX2d moved = test::rigidMotion(rest, angle, {1, 0}, {3, -2});
    const ArapResult rigid = deformer.solve(moved, options, &bent.vertices, bent.warmState.get());
    CHECK((rigid.vertices - test::rigidMotion(bar.vertices, angle, {1, 0}, {3, -2})).cwiseAbs().maxCoeff() < 1e-9);
    // Moved otherwise (the rigid pose is then no competitor): still exact and monotone.
    Eigen::MatrixX2d next = bentTargets;
    next.row(3) += Eigen::RowVector2d(0.3, -0.2);
    const ArapResult warm = deformer.solve(next, options, &bent.vertices, bent.warmState.get());
    CHECK(pinMiss(bar, pins, warm.vertices, next) < 1e-9);
    CHECK(nonIncreasing(warm));
  }
}

TEST_CASE("Two-step ARAP holds point pins exactly", "[two-step][pins]") {
  const Mesh2 bar = makeBar(6);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.07, 0.13}, {0.11, 0.81}, {3.93, 0.5}});
  Eigen::MatrixX2d targets(3, 2);
  for (int p = 0; p < 3; ++p) targets.row(p) = pins[p].rest(bar).transpose();
  targets.row(2) = Eigen::RowVector2d(2.5, 2.5);
  const TwoStepArapDeformer deformer(bar, pins);
  const Eigen::MatrixX2d X = deformer.solve(targets);
  CHECK(pinMiss(bar, pins, X, targets) < 1e-9);
  CHECK(pinMiss(bar, pins, deformer.similarityStep(targets), targets) < 1e-9);
}

TEST_CASE("A point the other pins already hold is refused, by index", "[arap][pins]") {
  const Mesh2 bar = makeBar(6);  // 21 columns, spacing 0.2
  std::vector<MeshPin> pins = vertexPins({0, 1, 20});
  // The midpoint of the edge between pinned vertices 0 and 1.
  pins.push_back(pointPins(bar, {{0.1, 0.0}})[0]);
  REQUIRE_FALSE(pins.back().isVertex());
  for (const auto& build : {+[](const Mesh2& m, const std::vector<MeshPin>& p) { ArapDeformer d(m, p); },
                            +[](const Mesh2& m, const std::vector<MeshPin>& p) { TwoStepArapDeformer d(m, p); }}) {
    try {
      build(bar, pins);
      FAIL("a point between pinned vertices was accepted");
    } catch (const InvalidInput& e) {
      CHECK(e.location() == "3");
    }
  }
}

TEST_CASE("Point pins stay exact through the multi-level drag", "[arap][pins][multires]") {
  const int ny = 30;  // 3,509 vertices: coarse levels are built
  const Mesh2 bar = makeBar(ny);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.013, 0.21}, {0.017, 0.79}, {3.981, 0.23}, {3.987, 0.77}});
  Eigen::MatrixX2d rest(4, 2);
  for (int p = 0; p < 4; ++p) rest.row(p) = pins[p].rest(bar).transpose();
  const ArapDeformer deformer(bar, pins);
  Eigen::MatrixX2d pose = bar.vertices;
  for (int step = 1; step <= 6; ++step) {
    Eigen::MatrixX2d targets = rest;
    targets.bottomRows(2) = test::rigidMotion(rest.bottomRows(2), step * M_PI / 12, {0, 0.5}, {0, 0});
    const ArapResult r = deformer.solve(targets, ArapSolveOptions{}, &pose);
    CHECK(pinMiss(bar, pins, r.vertices, targets) < 1e-9);
    CHECK(nonIncreasing(r));
    pose = r.vertices;
  }
  CHECK(test::invertedTriangles(bar, pose) == 0);
}

TEST_CASE("A single turning pin turns its component about the pin", "[arap][turn]") {
  const int ny = 6;
  const Mesh2 bar = makeBar(ny);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.05, 0.5}});
  const Eigen::MatrixX2d target = (Eigen::MatrixX2d(1, 2) << 1.0, 2.0).finished();
  const Eigen::Vector2d at = pins[0].rest(bar);
  const Eigen::MatrixX2d expected = test::rigidMotion(bar.vertices, M_PI / 2, at, Eigen::Vector2d(1, 2) - at);
  const ArapDeformer arap(bar, pins);
  const Eigen::MatrixX2d X = arap.solveTurning(target, {M_PI / 2});
  CHECK((X - expected).cwiseAbs().maxCoeff() < 1e-12);
  // The bar's end now lies across where it stood.
  CHECK(leftEndTurn(ny, X) == Approx(90).margin(1e-9));
}

TEST_CASE("A turning pin turns the bar's end, the rest bends, the energy never rises", "[arap][turn]") {
  const int ny = 11;
  const Mesh2 bar = makeBar(ny);
  const std::vector<MeshPin> pins = pointPins(bar, {{0.05, 0.5}, {3.95, 0.5}});
  Eigen::MatrixX2d targets(2, 2);
  for (int p = 0; p < 2; ++p) targets.row(p) = pins[p].rest(bar).transpose();
  const ArapDeformer deformer(bar, pins);
  ArapSolveOptions options;
  options.maxIterations = 200;
  options.tolerance = 1e-10;
  const ArapResult still = deformer.solve(targets, options);
  CHECK(std::abs(leftEndTurn(ny, still.vertices)) < 1);
  options.pinAngles = {M_PI / 2, std::nan("")};
  const ArapResult turned = deformer.solve(targets, options);
  CHECK(nonIncreasing(turned));
  CHECK(pinMiss(bar, pins, turned.vertices, targets) < 1e-9);
  const double turn = leftEndTurn(ny, turned.vertices);
  INFO("left end turned by " << turn << "°");
  CHECK(std::abs(turn - 90) < 10);
  CHECK(deformer.energy(turned.vertices, ArapEnergy::Elements, options.pinAngles) ==
        Approx(turned.energy.back()).epsilon(1e-9));
  // The spokes energy turns it the same way.
  ArapSolveOptions spokesOptions = options;
  spokesOptions.energy = ArapEnergy::Spokes;
  const ArapResult spokes = deformer.solve(targets, spokesOptions);
  CHECK(nonIncreasing(spokes));
  INFO("spokes: left end turned by " << leftEndTurn(ny, spokes.vertices) << "°");
  CHECK(std::abs(leftEndTurn(ny, spokes.vertices) - 90) < 15);
  // Two-step ARAP turns the pin's region in both steps, as far as ARAP does.
  const TwoStepArapDeformer twoStep(bar, pins);
  CHECK(std::abs(leftEndTurn(ny, twoStep.solve(targets))) < 1);
  const Eigen::MatrixX2d closed = twoStep.solveTurning(targets, options.pinAngles);
  CHECK(pinMiss(bar, pins, closed, targets) < 1e-9);
  INFO("two-step: left end turned by " << leftEndTurn(ny, closed) << "°");
  CHECK(std::abs(leftEndTurn(ny, closed) - 90) < 10);
  CHECK(test::invertedTriangles(bar, closed) == 0);
  // A half turn bends the bar without folding it.
  options.pinAngles = {M_PI / 4, std::nan("")};
  const ArapResult half = deformer.solve(targets, options);
  CHECK(std::abs(leftEndTurn(ny, half.vertices) - 45) < 10);
  CHECK(test::invertedTriangles(bar, half.vertices) == 0);
}

TEST_CASE("Two-step ARAP turns vertex and point pins by their angles in both steps", "[two-step][turn]") {
  const int ny = 11;
  const Mesh2 bar = makeBar(ny);
  const int nx = 4 * (ny - 1) + 1;
  // The left end's middle vertex and a point near the right end.
  std::vector<PinSpec> specs(2);
  specs[0].vertex = (ny / 2) * nx;
  specs[1].point = Eigen::Vector2d(3.95, 0.5);
  Mesh2 checked = bar;
  const std::vector<MeshPin> pins = resolvePins(bar, validateMesh(checked), specs);
  REQUIRE(pins[0].isVertex());
  REQUIRE_FALSE(pins[1].isVertex());
  Eigen::MatrixX2d rest(2, 2);
  for (int p = 0; p < 2; ++p) rest.row(p) = pins[p].rest(bar).transpose();
  const TwoStepArapDeformer twoStep(bar, pins);

  SECTION("a rigid motion of the pins with their own turn is reproduced exactly") {
    const double angle = 0.7;
    const Eigen::Vector2d centre(2, 0.5), shift(0.3, -1.1);
    const Eigen::MatrixX2d targets = test::rigidMotion(rest, angle, centre, shift);
    const Eigen::MatrixX2d X = twoStep.solveTurning(targets, {angle, angle});
    CHECK((X - test::rigidMotion(bar.vertices, angle, centre, shift)).cwiseAbs().maxCoeff() < 1e-9);
    // Turning one pin only, by its share of the motion, changes nothing either.
    const Eigen::MatrixX2d one = twoStep.solveTurning(targets, {angle, std::nan("")});
    CHECK((one - X).cwiseAbs().maxCoeff() < 1e-9);
  }
  SECTION("each end turns by its own angle, and the pins stay on their targets") {
    for (double degrees : {45.0, 90.0, 135.0}) {
      const double a = degrees * M_PI / 180;
      const Eigen::MatrixX2d X = twoStep.solveTurning(rest, {a, -a});
      INFO(degrees << "°: left end " << leftEndTurn(ny, X) << "°");
      CHECK(std::abs(leftEndTurn(ny, X) - degrees) < 0.12 * degrees);
      // The right end's direction, from its bottom to its top vertex.
      const Eigen::Vector2d d = X.row(ny * nx - 1) - X.row(nx - 1);
      const double right = std::atan2(-d.x(), d.y()) * 180 / M_PI;
      INFO("right end " << right << "°");
      CHECK(std::abs(right + degrees) < 0.12 * degrees);
      CHECK(pinMiss(bar, pins, X, rest) < 1e-9);
      // Like its plain bends, the closed form may fold a few triangles
      // inside a sharp S-bend (1 of 800 at 90°, 6 at 135°), none at 45°.
      CHECK(test::invertedTriangles(bar, X) <= (degrees < 60 ? 0 : 8));
    }
  }
  SECTION("a pin without an angle is not turned") {
    const Eigen::MatrixX2d X = twoStep.solveTurning(rest, {std::nan(""), std::nan("")});
    CHECK((X - twoStep.solve(rest)).cwiseAbs().maxCoeff() < 1e-12);
  }
}

TEST_CASE("Two-step ARAP turns at most kMaxTurningPins pins at once, and any of them later",
          "[two-step][turn]") {
  // 41 pins along the middle row of a 21-row bar, every other column.
  const int ny = 21, nx = 4 * (ny - 1) + 1;
  const Mesh2 bar = makeBar(ny);
  std::vector<int> pins;
  for (int i = 0; i < nx; i += 2) pins.push_back((ny / 2) * nx + i);
  const int np = static_cast<int>(pins.size());
  REQUIRE(np > kMaxTurningPins + 8);
  const Eigen::MatrixX2d targets = bar.vertices(pins, Eigen::all);
  const TwoStepArapDeformer twoStep(bar, pins);
  const auto turningFrom = [&](int first) {
    std::vector<double> angles(np, std::nan(""));
    for (int p = first; p < first + kMaxTurningPins; ++p) angles[p] = 0.01 * (p + 1);
    return angles;
  };
  const Eigen::MatrixX2d early = twoStep.solveTurning(targets, turningFrom(0));
  CHECK((early - twoStep.solve(targets)).cwiseAbs().maxCoeff() > 1e-4);
  // Other pins' turns push the first ones' constraints out; they come back the same.
  const Eigen::MatrixX2d late = twoStep.solveTurning(targets, turningFrom(np - kMaxTurningPins));
  CHECK((late - early).cwiseAbs().maxCoeff() > 1e-4);
  CHECK((twoStep.solveTurning(targets, turningFrom(0)) - early).cwiseAbs().maxCoeff() < 1e-12);
  // One pin more is refused, naming the first one past the limit.
  std::vector<double> tooMany = turningFrom(0);
  tooMany[kMaxTurningPins] = 0.5;
  try {
    twoStep.solveTurning(targets, tooMany);
    FAIL("more than kMaxTurningPins turning pins were accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "targets/" + std::to_string(kMaxTurningPins) + "/angle");
  }
}

TEST_CASE("Methods whose pins are points refuse an angle", "[pins][turn]") {
  Eigen::MatrixX2d rest(3, 2);
  rest << 0, 0, 1, 0, 0, 1;
  const MlsDeformer mls(rest, rest, MlsOptions{});
  try {
    mls.solveTurning(rest, {std::nan(""), 0.5, std::nan("")});
    FAIL("an angle was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "targets/1/angle");
  }
  CHECK(mls.solveTurning(rest, {std::nan(""), std::nan(""), std::nan("")}).isApprox(rest));
}

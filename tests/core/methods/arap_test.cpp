#include "core/methods/arap.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <thread>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "tests/core/test_support.h"

using namespace deform;
using test::barProblem;
using test::rigidMotion;

namespace {

constexpr double kRigidTolerance = 1e-9;

Eigen::MatrixX2d restOf(const Mesh2& mesh, const std::vector<int>& pins) {
  Eigen::MatrixX2d out(pins.size(), 2);
  for (size_t p = 0; p < pins.size(); ++p) out.row(p) = mesh.vertices.row(pins[p]);
  return out;
}

void checkMonotone(const ArapResult& r) {
  REQUIRE(r.energy.size() == static_cast<size_t>(r.iterations));
  double previous = r.initialEnergy;
  for (double e : r.energy) {
    CHECK(e <= previous);
    previous = e;
  }
}

ArapSolveOptions options(ArapEnergy energy, ArapAcceleration acceleration, int iterations) {
  ArapSolveOptions o;
  o.energy = energy;
  o.acceleration = acceleration;
  o.maxIterations = iterations;
  o.tolerance = 0;
  return o;
}

}  // namespace

TEST_CASE("ARAP with unmoved pins returns the rest shape", "[arap]") {
  const Mesh2 mesh = makeGrid(9, 5, 0, 0, 8, 4);
  const std::vector<int> pins = {0, 8, 44};
  const ArapDeformer deformer(mesh, pins);
  const ArapResult r = deformer.solve(restOf(mesh, pins), {});
  CHECK((r.vertices - mesh.vertices).cwiseAbs().maxCoeff() <= kRigidTolerance);
  CHECK(r.converged);
}

TEST_CASE("ARAP reproduces a rigid motion of all pins exactly, for both energies", "[arap]") {
  const Mesh2 mesh = makeGrid(21, 6, 0, 0, 4, 1);
  const std::vector<int> pins = {0, 20, 105, 125, 60};
  const ArapDeformer deformer(mesh, pins);
  const double angle = GENERATE(0.3, 2.5, -1.7);
  const Eigen::Vector2d centre(1, 0.5), shift(3, -2);
  const Eigen::MatrixX2d expected = rigidMotion(mesh.vertices, angle, centre, shift);
  for (ArapEnergy energy : {ArapEnergy::Elements, ArapEnergy::Spokes})
    for (ArapAcceleration acc :
         {ArapAcceleration::None, ArapAcceleration::Anderson, ArapAcceleration::Lbfgs}) {
      const ArapResult r = deformer.solve(rigidMotion(restOf(mesh, pins), angle, centre, shift),
                                          options(energy, acc, 50));
      CHECK((r.vertices - expected).cwiseAbs().maxCoeff() <= kRigidTolerance);
      const double last = r.energy.empty() ? r.initialEnergy : r.energy.back();
      CHECK(last <= 1e-18);
      // The warm start from the rigid answer stays put.
      const ArapResult again = deformer.solve(rigidMotion(restOf(mesh, pins), angle, centre, shift),
                                              options(energy, acc, 5), &r.vertices);
      CHECK((again.vertices - expected).cwiseAbs().maxCoeff() <= kRigidTolerance);
    }
}

TEST_CASE("ARAP energy never increases and pins land exactly on their targets", "[arap]") {
  const auto problem = barProblem(8);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  for (ArapEnergy energy : {ArapEnergy::Elements, ArapEnergy::Spokes})
    for (ArapAcceleration acc :
         {ArapAcceleration::None, ArapAcceleration::Anderson, ArapAcceleration::Lbfgs}) {
      const ArapResult r = deformer.solve(problem.targets, options(energy, acc, 60));
      checkMonotone(r);
      CHECK(r.energy.back() < r.initialEnergy);
      for (size_t p = 0; p < problem.pins.size(); ++p)
        CHECK(r.vertices.row(problem.pins[p]) == problem.targets.row(p));
      CHECK(deformer.energy(r.vertices, energy) == Approx(r.energy.back()).epsilon(1e-12));
    }
}

TEST_CASE("ARAP stops at the tolerance and warm starts from a previous pose", "[arap]") {
  const auto problem = barProblem(8);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  ArapSolveOptions o;
  o.maxIterations = 500;
  o.tolerance = 1e-4;
  const ArapResult cold = deformer.solve(problem.targets, o);
  CHECK(cold.converged);
  CHECK(cold.iterations < 500);
  const ArapResult warm = deformer.solve(problem.targets, o, &cold.vertices);
  CHECK(warm.iterations < cold.iterations);
  CHECK(warm.energy.back() <= cold.energy.back());
}

TEST_CASE("A component without pins stays put and one with a single pin translates", "[arap]") {
  const Mesh2 a = makeGrid(5, 3, 0, 0, 4, 2), b = makeGrid(4, 3, 6, 0, 9, 2),
              c = makeGrid(3, 3, 0, 5, 2, 7);
  Mesh2 mesh;
  mesh.vertices.resize(a.vertexCount() + b.vertexCount() + c.vertexCount(), 2);
  mesh.vertices << a.vertices, b.vertices, c.vertices;
  mesh.triangles.resize(a.triangleCount() + b.triangleCount() + c.triangleCount(), 3);
  const int ob = a.vertexCount(), oc = ob + b.vertexCount();
  mesh.triangles << a.triangles, (b.triangles.array() + ob).matrix(),
      (c.triangles.array() + oc).matrix();
  // Two pins on a (solved), one on b (translated), none on c (held).
  const std::vector<int> pins = {0, 14, ob + 5};
  const ArapDeformer deformer(mesh, pins);
  CHECK(deformer.freeCount() == a.vertexCount() - 2);
  Eigen::MatrixX2d targets = restOf(mesh, pins);
  targets.row(1) += Eigen::RowVector2d(0.5, 1.0);
  targets.row(2) += Eigen::RowVector2d(-2.0, 3.0);
  const ArapResult r = deformer.solve(targets, {});
  const Eigen::MatrixX2d movedB =
      mesh.vertices.middleRows(ob, b.vertexCount()).rowwise() + Eigen::RowVector2d(-2.0, 3.0);
  CHECK((r.vertices.middleRows(ob, b.vertexCount()) - movedB).cwiseAbs().maxCoeff() == 0);
  CHECK(r.vertices.bottomRows(c.vertexCount()) == mesh.vertices.bottomRows(c.vertexCount()));
  CHECK((r.vertices.topRows(a.vertexCount()) - mesh.vertices.topRows(a.vertexCount())).norm() >
        0.1);
}

TEST_CASE("ARAP rejects bad pins and targets, naming them", "[arap]") {
  const Mesh2 mesh = makeGrid(4, 4, 0, 0, 3, 3);
  CHECK_THROWS_AS(ArapDeformer(mesh, {0, 99}), InvalidInput);
  CHECK_THROWS_AS(ArapDeformer(mesh, {3, 3}), InvalidInput);
  const ArapDeformer deformer(mesh, {0, 15});
  try {
    deformer.solve(Eigen::MatrixX2d::Zero(3, 2));
    FAIL("a wrong target count was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "targets");
  }
  Eigen::MatrixX2d nan = Eigen::MatrixX2d::Zero(2, 2);
  nan(1, 0) = std::nan("");
  try {
    deformer.solve(nan);
    FAIL("a NaN target was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "targets/1");
  }
}

TEST_CASE("ARAP solves concurrently from several threads with identical results", "[arap]") {
  const auto problem = barProblem(10);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapResult reference =
      deformer.solve(problem.targets, options(ArapEnergy::Elements, ArapAcceleration::Lbfgs, 30));
  std::vector<ArapResult> results(4);
  std::vector<std::thread> threads;
  for (auto& r : results)
    threads.emplace_back([&] {
      r = deformer.solve(problem.targets,
                         options(ArapEnergy::Elements, ArapAcceleration::Lbfgs, 30));
    });
  for (auto& t : threads) t.join();
  for (const auto& r : results) CHECK(r.vertices == reference.vertices);
}

TEST_CASE("A deformer's reused working memory gives the answers fresh memory gives, concurrently too",
          "[arap]") {
  // 25 rows: a coarse level, so a cold start takes the coarse guess and a
  // warm one the multi-level correction, both in the kept workspaces.
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  REQUIRE(deformer.coarseLevels() == 1);
  Eigen::MatrixX2d further = problem.targets, furthest = problem.targets;
  for (Eigen::Index p = further.rows() / 2; p < further.rows(); ++p) {
    further(p, 1) += 0.05;
    furthest(p, 1) += 0.1;
  }
  ArapSolveOptions shortHistory;
  shortHistory.history = 2;
  shortHistory.tolerance = 1e-6;
  // A cold start, the drag's next request from its answer, and a solve with
  // another history length (a workspace of another shape).
  const auto chain = [&] {
    std::vector<ArapResult> out;
    out.push_back(deformer.solve(problem.targets, {}));
    out.push_back(deformer.solve(further, {}, &out[0].vertices, out[0].warmState.get()));
    out.push_back(deformer.solve(furthest, shortHistory, &out[1].vertices));
    return out;
  };
  const std::vector<ArapResult> first = chain();
  // Each of these is a different answer, so a stale workspace would show.
  CHECK(first[0].vertices != first[1].vertices);
  CHECK(first[1].vertices != first[2].vertices);
  CHECK(chain()[1].vertices == first[1].vertices);
  std::vector<std::vector<ArapResult>> results(4);
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = chain(); });
  for (auto& t : threads) t.join();
  for (const auto& r : results)
    for (size_t k = 0; k < first.size(); ++k) {
      CHECK(r[k].vertices == first[k].vertices);
      CHECK(r[k].iterations == first[k].iterations);
    }
}

TEST_CASE(
    "On the 9,850-vertex bar, 200 iterations reach libigl's elements energy and 1,000 leave no "
    "triangle inverted",
    "[arap][slow]") {
  const auto problem = barProblem(50);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  constexpr double kLibiglEnergyAfter200 = 0.15118;
  const ArapResult r200 = deformer.solve(
      problem.targets, options(ArapEnergy::Elements, ArapSolveOptions{}.acceleration, 200));
  const ArapResult plain =
      deformer.solve(problem.targets, options(ArapEnergy::Elements, ArapAcceleration::None, 200));
  std::printf("bar 9,850: energy after 200 iterations %.7f by default, %.7f plain (libigl %.5f)\n",
              r200.energy.back(), plain.energy.back(), kLibiglEnergyAfter200);
  CHECK(r200.energy.back() <= kLibiglEnergyAfter200);
  const ArapResult r1000 = deformer.solve(
      problem.targets, options(ArapEnergy::Elements, ArapSolveOptions{}.acceleration, 1000));
  CHECK(r1000.energy.back() <= r200.energy.back());
  CHECK(test::invertedTriangles(problem.mesh, r1000.vertices) == 0);
  // Edge-length spread: the pins force a stretch, so lengths cannot all be kept.
  double lo = INFINITY, hi = 0;
  for (int t = 0; t < problem.mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int i = problem.mesh.triangles(t, k), j = problem.mesh.triangles(t, (k + 1) % 3);
      const double ratio = (r1000.vertices.row(i) - r1000.vertices.row(j)).norm() /
                           (problem.mesh.vertices.row(i) - problem.mesh.vertices.row(j)).norm();
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
  std::printf("bar 9,850: after 1,000 iterations energy %.7f, edge length ratio in [%.3f, %.3f]\n",
              r1000.energy.back(), lo, hi);
}

TEST_CASE(
    "A cold start on the 9,850-vertex bar is within 1% of the converged energy in 12 iterations",
    "[arap][slow]") {
  const auto problem = barProblem(50);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapResult converged = deformer.solve(
      problem.targets, options(ArapEnergy::Elements, ArapSolveOptions{}.acceleration, 200));
  ArapSolveOptions defaults;
  defaults.maxIterations = 12;
  defaults.tolerance = 0;
  const ArapResult r = deformer.solve(problem.targets, defaults);
  std::printf("bar 9,850: cold start, energy after %d iterations %.7f, converged %.7f\n",
              r.iterations, r.energy.back(), converged.energy.back());
  CHECK(r.energy.back() <= 1.01 * converged.energy.back());
}

TEST_CASE("ARAP from a far warm start returns exactly to rest when the pins do", "[arap]") {
  const auto problem = barProblem(16);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapResult bent =
      deformer.solve(problem.targets, options(ArapEnergy::Elements, ArapAcceleration::Lbfgs, 10));
  const Eigen::MatrixX2d rest = restOf(problem.mesh, problem.pins);
  const ArapResult back = deformer.solve(
      rest, options(ArapEnergy::Elements, ArapAcceleration::Lbfgs, 10), &bent.vertices);
  CHECK((back.vertices - problem.mesh.vertices).cwiseAbs().maxCoeff() <= kRigidTolerance);
  // And to a rigid motion of the rest pose when the pins move rigidly.
  const Eigen::MatrixX2d moved =
      rigidMotion(problem.mesh.vertices, 0.7, Eigen::Vector2d(2, 0.5), Eigen::Vector2d(1, -2));
  Mesh2 movedMesh = problem.mesh;
  movedMesh.vertices = moved;
  const ArapResult rigid =
      deformer.solve(restOf(movedMesh, problem.pins),
                     options(ArapEnergy::Elements, ArapAcceleration::Lbfgs, 10), &bent.vertices);
  CHECK((rigid.vertices - moved).cwiseAbs().maxCoeff() <= kRigidTolerance);
}

TEST_CASE("A warm start whose energy overflows is ignored", "[arap]") {
  const Mesh2 mesh = makeGrid(6, 3, 0, 0, 5, 2);
  const std::vector<int> pins = {0, 5, 12, 17};
  const ArapDeformer deformer(mesh, pins);
  Eigen::MatrixX2d targets(4, 2);
  targets << 0, 0, 5, 1, 0, 2, 5, 3;
  const ArapSolveOptions options;
  const ArapResult fresh = deformer.solve(targets, options, nullptr);
  // Finite, but near the largest double: its energy is not a number.
  const Eigen::MatrixX2d far = Eigen::MatrixX2d::Constant(mesh.vertexCount(), 2, 1e308);
  const ArapResult warm = deformer.solve(targets, options, &far);
  CHECK(warm.vertices == fresh.vertices);
  CHECK(std::isfinite(warm.initialEnergy));
}

TEST_CASE("ARAP reports the relative energy change of its last iteration", "[arap]") {
  const auto problem = barProblem(8);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  ArapSolveOptions o;
  o.maxIterations = 4;
  o.tolerance = 0;
  const ArapResult r = deformer.solve(problem.targets, o);
  REQUIRE(r.iterations == 4);
  const double before = r.energy[2], after = r.energy[3];
  CHECK(r.relativeChange == Approx((before - after) / before).epsilon(1e-12));
  CHECK(r.relativeChange > 0);
  // Without an iteration nothing is known about the gap; at rest it is none.
  o.maxIterations = 0;
  CHECK(std::isnan(deformer.solve(problem.targets, o, &r.vertices).relativeChange));
  CHECK(deformer.solve(restOf(problem.mesh, problem.pins), {}).relativeChange == 0);
}

TEST_CASE("A warm drag on a mesh with a coarse level starts from the coarse correction",
          "[arap]") {
  // 25 rows: 2,425 vertices, enough free ones for a coarse level.
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  CHECK(deformer.coarseLevels() == 1);
  CHECK(ArapDeformer(barProblem(8).mesh, barProblem(8).pins).coarseLevels() == 0);
  const ArapResult previous = deformer.solve(problem.targets, {});
  // The next request of the drag: the swung column turned a further 6°.
  const Eigen::Vector2d centre(0, 0.5);
  Eigen::MatrixX2d targets = problem.targets;
  const size_t left = problem.pins.size() / 2;
  targets.bottomRows(problem.pins.size() - left) = rigidMotion(
      targets.bottomRows(problem.pins.size() - left), 6 * M_PI / 180, centre, {0, 0});
  ArapSolveOptions o;
  o.maxIterations = 1;
  o.tolerance = 0;
  o.coarseWarmStart = false;
  const ArapResult fineOnly = deformer.solve(targets, o, &previous.vertices);
  o.coarseWarmStart = true;
  const ArapResult coarse = deformer.solve(targets, o, &previous.vertices);
  checkMonotone(coarse);
  CHECK(coarse.initialEnergy < fineOnly.initialEnergy);
  CHECK(coarse.energy.back() < fineOnly.energy.back());
  for (size_t p = 0; p < problem.pins.size(); ++p)
    CHECK(coarse.vertices.row(problem.pins[p]) == targets.row(p));
  // Moved rigidly from a rigid pose, the pose stays exactly rigid.
  const Eigen::MatrixX2d rigidStart =
      rigidMotion(problem.mesh.vertices, 0.4, centre, {1, 2});
  const ArapResult rigid = deformer.solve(
      rigidMotion(restOf(problem.mesh, problem.pins), 1.1, centre, {-1, 0}), o, &rigidStart);
  CHECK((rigid.vertices - rigidMotion(problem.mesh.vertices, 1.1, centre, {-1, 0}))
            .cwiseAbs()
            .maxCoeff() <= kRigidTolerance);
}

namespace {

/// The bar's targets with the right column swung `degrees` about (0, ½).
Eigen::MatrixX2d swung(const test::BarProblem& problem, double degrees) {
  Eigen::MatrixX2d targets = restOf(problem.mesh, problem.pins);
  const size_t left = problem.pins.size() / 2;
  targets.bottomRows(problem.pins.size() - left) =
      rigidMotion(targets.bottomRows(problem.pins.size() - left), degrees * M_PI / 180,
                  Eigen::Vector2d(0, 0.5), {0, 0});
  return targets;
}

/// The lowest energy the fine iteration reaches from `pose` for `targets`.
double convergedFrom(const ArapDeformer& deformer, const Eigen::MatrixX2d& targets,
                     const Eigen::MatrixX2d& pose) {
  ArapSolveOptions o;
  o.maxIterations = 400;
  o.tolerance = 0;
  o.coarseWarmStart = false;
  const ArapResult r = deformer.solve(targets, o, &pose);
  return r.energy.empty() ? r.initialEnergy : r.energy.back();
}

}  // namespace

TEST_CASE("The multi-level warm start leaves a converged pose converged", "[arap]") {
  // The coarse levels minimise their energy less the linear term that makes
  // them agree with the fine level: from a converged pose with its targets
  // unchanged they have nothing to correct. (Without that term, the coarse
  // mesh's own answer would pull the pose away by its discretisation error.)
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const Eigen::MatrixX2d targets = swung(problem, 30);
  ArapSolveOptions tight;
  tight.maxIterations = 400;
  tight.tolerance = 0;
  const ArapResult converged = deformer.solve(targets, tight);
  const double energy = converged.energy.back();
  ArapSolveOptions o;
  o.maxIterations = 0;
  const ArapResult again = deformer.solve(targets, o, &converged.vertices);
  CHECK(again.initialEnergy <= energy * (1 + 1e-6));
  CHECK((again.vertices - converged.vertices).cwiseAbs().maxCoeff() <= 1e-3);
}

TEST_CASE("A drag answered with the default options stays within 1% of converged", "[arap]") {
  // Twenty requests along 40° of the bench bar's swing, each from the
  // previous answer, as a session's drag: every answer is near converged
  // for its own targets, with few fine iterations.
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  Eigen::MatrixX2d pose = deformer.solve(swung(problem, 2), ArapSolveOptions{}).vertices;
  int iterations = 0;
  constexpr int kRequests = 20;
  for (int i = 2; i <= kRequests; ++i) {
    const Eigen::MatrixX2d targets = swung(problem, 2.0 * i);
    const ArapResult r = deformer.solve(targets, ArapSolveOptions{}, &pose);
    checkMonotone(r);
    iterations += r.iterations;
    const double answered = r.energy.empty() ? r.initialEnergy : r.energy.back();
    INFO("request " << i);
    CHECK(answered <= 1.01 * convergedFrom(deformer, targets, r.vertices));
    for (size_t p = 0; p < problem.pins.size(); ++p)
      CHECK(r.vertices.row(problem.pins[p]) == targets.row(p));
    pose = r.vertices;
  }
  // From the multi-level start one or two iterations meet the default
  // tolerance (plain warm iterations run all ten).
  CHECK(iterations <= 2 * (kRequests - 1));
}

TEST_CASE("After the bar snaps through, the multi-level start keeps the drag at few iterations",
          "[arap][multires]") {
  // The bench bar's whole 90° swing in 1.5° requests. Near 60° the bent bar
  // stops being a minimum and snaps to another shape; the coarse level,
  // stiffer, then has no minimum near the new one, and its longer iterations
  // would carry the correction off (six or more fine iterations a request
  // afterwards). Its earlier pose competes, and the fine level takes the
  // better one: the requests after the snap need one or two iterations.
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  Eigen::MatrixX2d pose = deformer.solve(swung(problem, 1.5), ArapSolveOptions{}).vertices;
  std::shared_ptr<const ArapWarmState> state;
  std::vector<int> after;
  for (int i = 2; i <= 60; ++i) {
    const Eigen::MatrixX2d targets = swung(problem, 1.5 * i);
    ArapResult r = deformer.solve(targets, ArapSolveOptions{}, &pose, state.get());
    INFO("request " << i);
    checkMonotone(r);
    for (size_t p = 0; p < problem.pins.size(); ++p)
      CHECK(r.vertices.row(problem.pins[p]) == targets.row(p));
    if (i >= 50) {
      after.push_back(r.iterations);
      const double answered = r.energy.empty() ? r.initialEnergy : r.energy.back();
      CHECK(answered <= 1.02 * convergedFrom(deformer, targets, r.vertices));
    }
    pose = std::move(r.vertices);
    state = std::move(r.warmState);
  }
  std::sort(after.begin(), after.end());
  CHECK(after[after.size() / 2] <= 2);
}

TEST_CASE("An answer's warm state starts the next solve as its pose alone would", "[arap]") {
  // The warm state carries the answer's gradient, which the multi-level
  // start would otherwise compute again; given with its own answer it
  // changes nothing, and a state from another deformer, or from a solve with
  // other pin angles, is ignored.
  const auto problem = barProblem(25);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapResult first = deformer.solve(swung(problem, 20), ArapSolveOptions{});
  REQUIRE(first.warmState);
  const Eigen::MatrixX2d next = swung(problem, 24);
  const ArapResult recomputed = deformer.solve(next, ArapSolveOptions{}, &first.vertices);
  const ArapResult reused =
      deformer.solve(next, ArapSolveOptions{}, &first.vertices, first.warmState.get());
  CHECK(reused.iterations == recomputed.iterations);
  CHECK((reused.vertices - recomputed.vertices).cwiseAbs().maxCoeff() <= 1e-12);

  // The start does read it: with another pose's state it starts elsewhere.
  const ArapResult other = deformer.solve(swung(problem, 60), ArapSolveOptions{});
  const ArapResult misled =
      deformer.solve(next, ArapSolveOptions{}, &first.vertices, other.warmState.get());
  CHECK(misled.initialEnergy != recomputed.initialEnergy);

  const ArapDeformer twin(problem.mesh, problem.pins);
  const ArapResult fromTwin =
      twin.solve(next, ArapSolveOptions{}, &first.vertices, other.warmState.get());
  const ArapResult twinAlone = twin.solve(next, ArapSolveOptions{}, &first.vertices);
  CHECK(fromTwin.vertices == twinAlone.vertices);

  ArapSolveOptions turned;
  turned.pinAngles.assign(problem.pins.size(), NAN);
  turned.pinAngles[0] = 0.2;
  const ArapResult turnedFirst = deformer.solve(swung(problem, 60), turned);
  const ArapResult unturned =
      deformer.solve(next, ArapSolveOptions{}, &first.vertices, turnedFirst.warmState.get());
  CHECK(unturned.vertices == recomputed.vertices);
}

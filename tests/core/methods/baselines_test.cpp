#include "core/methods/baselines.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <thread>

#include "core/base/errors.h"

using namespace deform;

namespace {

/// Exact reproduction, relative to the size of the point set.
constexpr double kExactTolerance = 1e-9;

/// n points uniformly in [x0, x0 + size]², from a seeded generator.
Eigen::MatrixX2d randomPoints(std::mt19937& rng, int n, double x0, double size) {
  std::uniform_real_distribution<double> u(x0, x0 + size);
  Eigen::MatrixX2d p(n, 2);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng);
  return p;
}

Eigen::MatrixX2d apply(const Eigen::Matrix<double, 2, 3>& A, const Eigen::MatrixX2d& p) {
  return (p * A.leftCols<2>().transpose()).rowwise() + A.col(2).transpose();
}

double maxDifference(const Eigen::MatrixX2d& a, const Eigen::MatrixX2d& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

std::string location(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.location();
  }
  return "(no exception)";
}

/// A generic affine map, in pixel-like units.
Eigen::Matrix<double, 2, 3> someAffine() {
  Eigen::Matrix<double, 2, 3> A;
  A << 1.3, -0.4, 120.0, 0.25, 0.8, -35.0;
  return A;
}

}  // namespace

TEST_CASE("The affine interpolant reproduces an affine map of the pins exactly", "[baselines]") {
  std::mt19937 rng(7);
  const int pins = GENERATE(3, 4, 25);
  // Pixel coordinates far from the origin: the fit must be well conditioned there.
  const Eigen::MatrixX2d rest = randomPoints(rng, pins, 1000, 600);
  const Eigen::MatrixX2d points = randomPoints(rng, 500, 900, 800);
  const Eigen::Matrix<double, 2, 3> A = someAffine();
  const AffineInterpolant affine(rest, points);
  CHECK(affine.pinCount() == pins);
  CHECK(affine.pointCount() == 500);
  const Eigen::MatrixX2d targets = apply(A, rest);
  const double tolerance = kExactTolerance * 1000;
  CHECK(maxDifference(affine.solve(targets), apply(A, points)) <= tolerance);
  CHECK((affine.transform(targets) - A).cwiseAbs().maxCoeff() <= kExactTolerance);
  CHECK((AffineInterpolant::fit(rest, targets) - A).cwiseAbs().maxCoeff() <= kExactTolerance);
}

TEST_CASE("The affine interpolant is the least-squares fit: its residual is orthogonal to [p 1]",
          "[baselines]") {
  std::mt19937 rng(11);
  const Eigen::MatrixX2d rest = randomPoints(rng, 12, 0, 10);
  const Eigen::MatrixX2d targets = randomPoints(rng, 12, -5, 20);
  const AffineInterpolant affine(rest, rest);
  const Eigen::MatrixX2d residual = affine.solve(targets) - targets;
  Eigen::Matrix<double, Eigen::Dynamic, 3> Q(12, 3);
  Q << rest, Eigen::VectorXd::Ones(12);
  CHECK((Q.transpose() * residual).cwiseAbs().maxCoeff() <= 1e-10);
  CHECK(residual.norm() > 1);  // random targets are not affine
}

TEST_CASE("The thin-plate spline passes exactly through its pins", "[baselines]") {
  std::mt19937 rng(3);
  const int pins = GENERATE(3, 10, 60);
  const Eigen::MatrixX2d rest = randomPoints(rng, pins, 200, 400);
  const Eigen::MatrixX2d targets = randomPoints(rng, pins, 150, 500);
  const ThinPlateSpline spline(rest, rest);
  CHECK(spline.pinCount() == pins);
  CHECK(maxDifference(spline.solve(targets), targets) <= kExactTolerance * 500);
}

TEST_CASE("The thin-plate spline reproduces an affine map exactly", "[baselines]") {
  std::mt19937 rng(5);
  const Eigen::MatrixX2d rest = randomPoints(rng, 20, 1000, 600);
  // Enough points for the product to run in parallel blocks.
  const Eigen::MatrixX2d points = randomPoints(rng, 5000, 900, 800);
  const Eigen::Matrix<double, 2, 3> A = someAffine();
  const ThinPlateSpline spline(rest, points);
  CHECK(maxDifference(spline.solve(apply(A, rest)), apply(A, points)) <= kExactTolerance * 1000);
  // No bending: the kernel weights vanish.
  const Eigen::MatrixX2d c = spline.coefficients(apply(A, rest));
  CHECK(c.topRows(20).cwiseAbs().maxCoeff() <= kExactTolerance * 1000);
}

TEST_CASE("Regularised thin-plate splines stop interpolating and tend to the affine fit",
          "[baselines]") {
  std::mt19937 rng(13);
  const Eigen::MatrixX2d rest = randomPoints(rng, 15, 0, 100);
  const Eigen::MatrixX2d targets = rest + randomPoints(rng, 15, -10, 20);
  const Eigen::MatrixX2d points = randomPoints(rng, 200, 0, 100);
  const double exactMiss = maxDifference(ThinPlateSpline(rest, rest).solve(targets), targets);
  const double slightMiss =
      maxDifference(ThinPlateSpline(rest, rest, 1e-3).solve(targets), targets);
  const double strongMiss = maxDifference(ThinPlateSpline(rest, rest, 1.0).solve(targets), targets);
  CHECK(exactMiss <= kExactTolerance * 100);
  CHECK(slightMiss > 1e3 * exactMiss);
  CHECK(slightMiss < 1.0);  // close: the displacements are up to 10
  CHECK(strongMiss > slightMiss);
  // As λ grows, the bending part is priced out and the least-squares affine fit remains.
  const Eigen::MatrixX2d stiff = ThinPlateSpline(rest, points, 1e9).solve(targets);
  CHECK(maxDifference(stiff, AffineInterpolant(rest, points).solve(targets)) <= 1e-4);
}

TEST_CASE("The baselines reject too few, collinear, coincident or non-finite pins, naming them",
          "[baselines]") {
  const Eigen::MatrixX2d points = Eigen::MatrixX2d::Zero(4, 2);
  Eigen::MatrixX2d two(2, 2), collinear(4, 2), good(4, 2);
  two << 0, 0, 1, 1;
  collinear << 0, 0, 1, 1, 2, 2, -5, -5;
  good << 0, 0, 1, 0, 0, 1, 1, 1;
  Eigen::MatrixX2d coincident = good;
  coincident.row(3) = coincident.row(1);
  Eigen::MatrixX2d nanRest = good, nanPoints = points;
  nanRest(1, 1) = std::nan("");
  nanPoints(2, 0) = INFINITY;

  CHECK(location([&] { AffineInterpolant(two, points); }) == "rest");
  CHECK(location([&] { AffineInterpolant(collinear, points); }) == "rest");
  CHECK(location([&] { AffineInterpolant(nanRest, points); }) == "rest/1");
  CHECK(location([&] { AffineInterpolant(good, nanPoints); }) == "points/2");
  CHECK(location([&] { AffineInterpolant::fit(two, two); }) == "rest");
  // Coincident pins are fine for a least-squares fit.
  CHECK_NOTHROW(AffineInterpolant(coincident, points));

  CHECK(location([&] { ThinPlateSpline(two, points); }) == "rest");
  CHECK(location([&] { ThinPlateSpline(collinear, points); }) == "rest");
  CHECK(location([&] { ThinPlateSpline(coincident, points); }) == "rest/3");
  CHECK(location([&] { ThinPlateSpline(nanRest, points); }) == "rest/1");
  CHECK(location([&] { ThinPlateSpline(good, nanPoints); }) == "points/2");
  CHECK(location([&] { ThinPlateSpline(good, points, -1); }) == "regularization");
  CHECK(location([&] { ThinPlateSpline(good, points, NAN); }) == "regularization");

  const AffineInterpolant affine(good, points);
  const ThinPlateSpline spline(good, points);
  Eigen::MatrixX2d nanTargets = good;
  nanTargets(2, 0) = std::nan("");
  CHECK(location([&] { affine.solve(two); }) == "targets");
  CHECK(location([&] { affine.transform(nanTargets); }) == "targets/2");
  CHECK(location([&] { spline.solve(two); }) == "targets");
  CHECK(location([&] { spline.solve(nanTargets); }) == "targets/2");
}

TEST_CASE("The baselines deform concurrently from several threads with identical results",
          "[baselines]") {
  std::mt19937 rng(17);
  const Eigen::MatrixX2d rest = randomPoints(rng, 30, 0, 100);
  const Eigen::MatrixX2d targets = rest + randomPoints(rng, 30, -10, 20);
  const ThinPlateSpline spline(rest, randomPoints(rng, 20000, 0, 100));
  const Eigen::MatrixX2d reference = spline.solve(targets);
  std::vector<Eigen::MatrixX2d> results(4);
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = spline.solve(targets); });
  for (auto& t : threads) t.join();
  for (const auto& r : results) CHECK(r == reference);
}

#include "core/methods/arap_interpolation.h"

#include <Eigen/LU>
#include <Eigen/QR>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <thread>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap.h"
#include "tests/core/test_support.h"

using namespace deform;
using test::invertedTriangles;
using test::rigidMotion;
using Anchor = ArapInterpolationOptions::Anchor;

namespace {

/// Key poses must come out to this fraction of the shape's size.
constexpr double kKeyTolerance = 1e-9;
/// Rigid frames keep pairwise distances to this fraction of the shape's size.
constexpr double kRigidTolerance = 1e-9;

double sizeOf(const Eigen::MatrixX2d& pose) {
  return (pose.colwise().maxCoeff() - pose.colwise().minCoeff()).norm();
}

double maxDistance(const Eigen::MatrixX2d& a, const Eigen::MatrixX2d& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

/// Largest change of any pairwise distance between two poses of one vertex set.
double pairwiseDistortion(const Eigen::MatrixX2d& a, const Eigen::MatrixX2d& b) {
  double worst = 0;
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = i + 1; j < a.rows(); ++j)
      worst =
          std::max(worst, std::abs((a.row(i) - a.row(j)).norm() - (b.row(i) - b.row(j)).norm()));
  return worst;
}

/// Angle difference wrapped into (−π, π].
double wrapped(double angle) { return std::remainder(angle, 2 * M_PI); }

double directionOf(const Eigen::MatrixX2d& pose, int from, int to) {
  const Eigen::RowVector2d d = pose.row(to) - pose.row(from);
  return std::atan2(d.y(), d.x());
}

Eigen::Matrix2d rotation(double angle) {
  Eigen::Matrix2d R;
  R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  return R;
}

/// Edge vectors (corner 1 − corner 0, corner 2 − corner 0) of triangle f, as columns.
Eigen::Matrix2d edges(const Eigen::MatrixX2d& pose, const Eigen::MatrixX3i& F, Eigen::Index f) {
  Eigen::Matrix2d E;
  E.col(0) = (pose.row(F(f, 1)) - pose.row(F(f, 0))).transpose();
  E.col(1) = (pose.row(F(f, 2)) - pose.row(F(f, 0))).transpose();
  return E;
}

/// Meshes side by side: vertices and (offset) triangles concatenated.
Mesh2 concatenate(const std::vector<Mesh2>& parts) {
  Mesh2 out;
  int nv = 0, nf = 0;
  for (const auto& m : parts) {
    nv += m.vertexCount();
    nf += m.triangleCount();
  }
  out.vertices.resize(nv, 2);
  out.triangles.resize(nf, 3);
  int ov = 0, of = 0;
  for (const auto& m : parts) {
    out.vertices.middleRows(ov, m.vertexCount()) = m.vertices;
    out.triangles.middleRows(of, m.triangleCount()) = m.triangles.array() + ov;
    ov += m.vertexCount();
    of += m.triangleCount();
  }
  return out;
}

/// The frame at t by a dense least-squares solve of the documented energy
/// Σ_t area_t ‖∇_A X − R(tθ_t)((1 − t)I + tS_t)‖²_F, with S_t = R(θ_t)ᵀ J_t,
/// then the translation that puts the area centroid on its straight line.
Eigen::MatrixX2d denseFrame(const ArapInterpolator& interp, double t) {
  const Eigen::MatrixX2d &A = interp.from(), &B = interp.to();
  const Eigen::MatrixX3i& F = interp.mesh().triangles;
  const Eigen::Index nv = A.rows(), nf = F.rows();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(2 * nf, nv);
  Eigen::MatrixXd rhs(2 * nf, 2);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Matrix2d P = edges(A, F, f), Q = edges(B, F, f);
    const Eigen::Matrix2d Pinv = P.inverse(), J = Q * Pinv;
    const double w = std::sqrt(0.5 * std::abs(P.determinant()));
    const double theta = interp.angles()[f];
    const Eigen::Matrix2d S = rotation(theta).transpose() * J;
    const Eigen::Matrix2d Jt =
        rotation(t * theta) * ((1 - t) * Eigen::Matrix2d::Identity() + t * S);
    const Eigen::RowVector2d g1 = Pinv.row(0), g2 = Pinv.row(1), g0 = -g1 - g2;
    for (int j = 0; j < 2; ++j) {
      G(2 * f + j, F(f, 0)) += w * g0[j];
      G(2 * f + j, F(f, 1)) += w * g1[j];
      G(2 * f + j, F(f, 2)) += w * g2[j];
      rhs.row(2 * f + j) = w * Jt.col(j).transpose();
    }
  }
  Eigen::MatrixX2d X = G.completeOrthogonalDecomposition().solve(rhs);
  const Eigen::VectorXd m = lumpedMass(Mesh2{A, F});
  const Eigen::RowVector2d target =
      ((1 - t) * (m.transpose() * A) + t * (m.transpose() * B)) / m.sum();
  const Eigen::RowVector2d now = (m.transpose() * X) / m.sum();
  X.rowwise() += target - now;
  return X;
}

/// A smooth, non-rigid bend and shear of a pose.
Eigen::MatrixX2d bent(const Eigen::MatrixX2d& p) {
  Eigen::MatrixX2d out(p.rows(), 2);
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double x = p(i, 0), y = p(i, 1), phi = 0.6 * x;
    out(i, 0) = (3 - y) * std::sin(phi) + 0.1 * y * y;
    out(i, 1) = 3 - (3 - y) * std::cos(phi) + 0.05 * x;
  }
  return out;
}

}  // namespace

TEST_CASE(
    "ARAP interpolation passes through both key poses, and its solves from A and from B agree",
    "[interpolation]") {
  const auto problem = test::barProblem(8);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const Eigen::MatrixX2d deformed = deformer.solve(problem.targets);
  const Anchor anchor = GENERATE(Anchor::Centroid, Anchor::Vertex);
  ArapInterpolationOptions options;
  options.anchor = anchor;
  options.anchorVertex = 17;
  SECTION("from the rest bar to an ARAP-deformed bar") {
    const ArapInterpolator interp(problem.mesh, problem.mesh.vertices, deformed, options);
    const double size = sizeOf(deformed);
    CHECK(maxDistance(interp.frame(0), problem.mesh.vertices) <= kKeyTolerance * size);
    CHECK(maxDistance(interp.frame(1), deformed) <= kKeyTolerance * size);
    // Offsets are solved from A below t = ½ and from B from ½ on.
    CHECK(maxDistance(interp.frame(std::nextafter(0.5, 0.0)), interp.frame(0.5)) <=
          kKeyTolerance * size);
    CHECK(maxDistance(interp.frame(0.5), linearBlend(problem.mesh.vertices, deformed, 0.5)) >
          0.01 * size);
  }
  SECTION("between two deformed poses, neither of them the rest pose") {
    const Eigen::MatrixX2d from = bent(problem.mesh.vertices);
    const ArapInterpolator interp(problem.mesh, from, deformed, options);
    const double size = sizeOf(from);
    CHECK(maxDistance(interp.frame(0), from) <= kKeyTolerance * size);
    CHECK(maxDistance(interp.frame(1), deformed) <= kKeyTolerance * size);
    CHECK(maxDistance(interp.frame(std::nextafter(0.5, 0.0)), interp.frame(0.5)) <=
          kKeyTolerance * size);
  }
}

TEST_CASE("ARAP interpolation frames minimise the documented energy, also when extrapolating",
          "[interpolation]") {
  // A dense least-squares solve of the energy, written out independently.
  const Mesh2 mesh = makeGrid(6, 4, 0, 0, 5, 3);
  std::mt19937 rng(20000);
  std::uniform_real_distribution<double> jitter(-0.15, 0.15);
  Eigen::MatrixX2d from = mesh.vertices, to = bent(mesh.vertices);
  for (Eigen::Index i = 0; i < from.rows(); ++i)
    for (int c = 0; c < 2; ++c) {
      from(i, c) += jitter(rng);
      to(i, c) += jitter(rng);
    }
  const ArapInterpolator interp(mesh, from, to);
  // Each angle is that of a polar decomposition: R(θ)ᵀ J is symmetric.
  for (int f = 0; f < mesh.triangleCount(); ++f) {
    const Eigen::Matrix2d P = edges(from, mesh.triangles, f), Q = edges(to, mesh.triangles, f);
    const Eigen::Matrix2d S = rotation(interp.angles()[f]).transpose() * Q * P.inverse();
    CHECK(std::abs(S(0, 1) - S(1, 0)) <= 1e-12 * S.norm());
  }
  const double size = sizeOf(from);
  for (double t : {-0.4, 0.0, 0.3, 0.5, 0.7, 1.0, 1.6}) {
    INFO("t = " << t);
    CHECK(maxDistance(interp.frame(t), denseFrame(interp, t)) <= 1e-10 * size);
  }
}

TEST_CASE(
    "ARAP interpolation keeps the two-link arm's links their length, where a linear blend shrinks the "
    "forearm to 22%",
    "[interpolation]") {
  // A strip 2 long and 0.1 wide: upper arm x ∈ [0, 1], forearm x ∈ [1, 2],
  // vertex j·nx + i at (0.05 i, 0.05 j). Pose A hangs straight along +x.
  constexpr int nx = 41;
  const Mesh2 mesh = makeGrid(nx, 3, 0, 0, 2, 0.1);
  const Eigen::Vector2d shoulder(0, 0.05), elbow(1, 0.05);
  constexpr double kUpper = M_PI / 2, kFore = 155 * M_PI / 180;
  // Pose B: the upper arm turned 90° about the shoulder, the forearm 155° in
  // total about the (moved) elbow, the elbow column halfway between.
  const Eigen::Vector2d movedElbow = shoulder + rotation(kUpper) * (elbow - shoulder);
  Eigen::MatrixX2d pose = mesh.vertices;
  for (int v = 0; v < mesh.vertexCount(); ++v) {
    const Eigen::Vector2d p = mesh.vertices.row(v);
    const double x = p.x();
    const double angle = x < 1 - 1e-9 ? kUpper : x > 1 + 1e-9 ? kFore : 0.5 * (kUpper + kFore);
    pose.row(v) = (movedElbow + rotation(angle) * (p - elbow)).transpose();
  }
  REQUIRE(invertedTriangles(mesh, pose) == 0);

  const ArapInterpolator interp(mesh, mesh.vertices, pose);
  auto midline = [](int i) { return nx + i; };  // row j = 1, y = 0.05
  auto length = [&](const Eigen::MatrixX2d& X, int i0, int i1) {
    return (X.row(midline(i1)) - X.row(midline(i0))).norm() /
           (mesh.vertices.row(midline(i1)) - mesh.vertices.row(midline(i0))).norm();
  };
  const Eigen::MatrixX2d rigid = interp.frame(0.5), blend = linearBlend(mesh.vertices, pose, 0.5);
  // Upper arm from x = 0.05 to 0.9, forearm from 1.1 to 1.95: clear of the elbow.
  const double rigidUpper = length(rigid, 1, 18), rigidFore = length(rigid, 22, 39);
  const double blendUpper = length(blend, 1, 18), blendFore = length(blend, 22, 39);
  std::printf(
      "two-link arm at t = 0.5: ARAP upper arm %.2f%%, forearm %.2f%%; linear blend "
      "upper arm %.2f%%, forearm %.2f%%\n",
      100 * rigidUpper, 100 * rigidFore, 100 * blendUpper, 100 * blendFore);
  CHECK(rigidUpper >= 0.99);
  CHECK(rigidUpper <= 1.01);
  CHECK(rigidFore >= 0.99);
  CHECK(rigidFore <= 1.01);
  CHECK(blendFore == Approx(std::cos(kFore / 2)).margin(1e-9));  // the chord across the arc
  CHECK(blendFore >= 0.19);
  CHECK(blendFore <= 0.25);
  // The links turn by half their angles.
  CHECK(std::abs(wrapped(directionOf(rigid, midline(1), midline(18)) - kUpper / 2)) < 0.02);
  CHECK(std::abs(wrapped(directionOf(rigid, midline(22), midline(39)) - kFore / 2)) < 0.02);
  for (double t : {0.25, 0.5, 0.75}) CHECK(invertedTriangles(mesh, interp.frame(t)) == 0);
}

TEST_CASE(
    "ARAP interpolation of a rigid 270° turn is rigid at every frame and turns −90° the short way",
    "[interpolation]") {
  const Mesh2 mesh = makeGrid(9, 5, 0, 0, 4, 2);
  const Eigen::Vector2d centre(1, 3);
  const Eigen::MatrixX2d turned = rigidMotion(mesh.vertices, 1.5 * M_PI, centre, {0, 0});
  const ArapInterpolator interp(mesh, mesh.vertices, turned);
  for (int f = 0; f < mesh.triangleCount(); ++f) CHECK(interp.angles()[f] == Approx(-M_PI / 2));
  const double size = sizeOf(mesh.vertices);
  const Eigen::Vector2d centroidA(2, 1);  // the grid's area centroid
  const Eigen::Vector2d centroidB = centre + rotation(1.5 * M_PI) * (centroidA - centre);
  for (double t : {0.1, 0.25, 0.5, 0.75, 0.9}) {
    INFO("t = " << t);
    const Eigen::MatrixX2d X = interp.frame(t);
    CHECK(pairwiseDistortion(X, mesh.vertices) <= kRigidTolerance * size);
    CHECK(invertedTriangles(mesh, X) == 0);
    // The bottom edge, along +x in A, has turned by −90°·t.
    CHECK(std::abs(wrapped(directionOf(X, 0, 8) + 0.5 * M_PI * t)) <= 1e-9);
    // The centroid moves on the straight line.
    const Eigen::Vector2d centroid = X.colwise().mean().transpose();
    CHECK((centroid - ((1 - t) * centroidA + t * centroidB)).norm() <= 1e-9 * size);
  }
}

TEST_CASE("ARAP interpolation bends a strip curled through 270° without inverting a triangle",
          "[interpolation]") {
  // Strip [0,4]×[0,0.2]; pose B rolls its midline y = 0.1 onto a circular arc
  // of length 4 turning through 270° (the inside compressed, the outside stretched).
  constexpr int nx = 81, ny = 5;
  constexpr double kLength = 4, kTurn = 1.5 * M_PI, kRadius = kLength / kTurn;
  const Mesh2 mesh = makeGrid(nx, ny, 0, 0, kLength, 0.2);
  Eigen::MatrixX2d curled(mesh.vertexCount(), 2);
  for (int v = 0; v < mesh.vertexCount(); ++v) {
    const double phi = mesh.vertices(v, 0) / kRadius, offset = mesh.vertices(v, 1) - 0.1;
    curled(v, 0) = kRadius * std::sin(phi) - offset * std::sin(phi);
    curled(v, 1) = kRadius * (1 - std::cos(phi)) + offset * std::cos(phi);
  }
  REQUIRE(invertedTriangles(mesh, curled) == 0);
  const ArapInterpolator interp(mesh, mesh.vertices, curled);
  // The far end's triangles turn by more than 180°.
  CHECK(interp.angles().maxCoeff() > 1.4 * M_PI);
  CHECK(interp.angles().minCoeff() > -0.01);

  auto midline = [](int i) { return 2 * nx + i; };  // row j = 2, y = 0.1
  const double restEdge = kLength / (nx - 1);
  const Eigen::MatrixX2d X = interp.frame(0.5), blend = linearBlend(mesh.vertices, curled, 0.5);
  double lo = INFINITY, hi = 0, total = 0, blendTotal = 0;
  for (int i = 0; i + 1 < nx; ++i) {
    const double edge = (X.row(midline(i + 1)) - X.row(midline(i))).norm() / restEdge;
    lo = std::min(lo, edge);
    hi = std::max(hi, edge);
    total += edge / (nx - 1);
    blendTotal += (blend.row(midline(i + 1)) - blend.row(midline(i))).norm() / kLength;
  }
  const double endTurn = directionOf(X, midline(nx - 2), midline(nx - 1));
  std::printf(
      "strip curled by 270°, t = 0.5: ARAP midline %.2f%% of its length (edges %.3f–%.3f), "
      "end turned %.1f°, %d inverted; linear blend midline %.2f%%, %d inverted\n",
      100 * total, lo, hi, endTurn * 180 / M_PI, invertedTriangles(mesh, X), 100 * blendTotal,
      invertedTriangles(mesh, blend));
  CHECK(invertedTriangles(mesh, X) == 0);
  CHECK(lo >= 0.97);
  CHECK(hi <= 1.03);
  CHECK(total == Approx(1).margin(0.01));
  // Halfway round the curl: the end points along 135°.
  CHECK(std::abs(wrapped(endTurn - kTurn / 2)) < 3 * M_PI / 180);
  for (double t : {0.25, 0.75}) CHECK(invertedTriangles(mesh, interp.frame(t)) == 0);
}

TEST_CASE("ARAP interpolation moves each component on its own, and unreferenced vertices linearly",
          "[interpolation]") {
  const Mesh2 a = makeGrid(4, 4, 0, 0, 1, 1), b = makeGrid(4, 4, 3, 0, 4, 1),
              c = makeGrid(3, 3, 0, 3, 1, 4);
  Mesh2 mesh = concatenate({a, b, c});
  const int ob = a.vertexCount(), oc = ob + b.vertexCount(), loose = oc + c.vertexCount();
  mesh.vertices.conservativeResize(loose + 1, 2);
  mesh.vertices.row(loose) << 5, 5;  // referenced by no triangle
  // B: a turned 120° about its centre, b translated, c turned 270° about its
  // centre (interpolated as −90°), the loose vertex moved.
  Eigen::MatrixX2d to = mesh.vertices;
  const Eigen::Vector2d ca(0.5, 0.5), cc(0.5, 3.5), shift(1, 2);
  to.topRows(ob) = rigidMotion(a.vertices, 2 * M_PI / 3, ca, {0, 0});
  to.middleRows(ob, b.vertexCount()).rowwise() += shift.transpose();
  to.middleRows(oc, c.vertexCount()) = rigidMotion(c.vertices, 1.5 * M_PI, cc, {0, 0});
  to.row(loose) << 7, 5;

  const Anchor anchor = GENERATE(Anchor::Centroid, Anchor::Vertex);
  ArapInterpolationOptions options;
  options.anchor = anchor;
  options.anchorVertex = 0;  // a corner of a
  const ArapInterpolator interp(mesh, mesh.vertices, to, options);
  CHECK(interp.componentCount() == 3);
  const Eigen::MatrixX2d X = interp.frame(0.5);
  if (anchor == Anchor::Centroid) {
    CHECK(maxDistance(X.topRows(ob), rigidMotion(a.vertices, M_PI / 3, ca, {0, 0})) <= 1e-9);
  } else {
    // The anchor corner moves halfway along its straight line; a turns 60° about it.
    const Eigen::Vector2d corner = 0.5 * (mesh.vertices.row(0) + to.row(0)).transpose();
    const Eigen::Vector2d restCorner = mesh.vertices.row(0).transpose();
    CHECK(maxDistance(X.topRows(ob),
                      rigidMotion(a.vertices, M_PI / 3, restCorner, corner - restCorner)) <= 1e-9);
  }
  CHECK(maxDistance(X.middleRows(ob, b.vertexCount()),
                    b.vertices.rowwise() + 0.5 * shift.transpose()) <= 1e-9);
  CHECK(maxDistance(X.middleRows(oc, c.vertexCount()),
                    rigidMotion(c.vertices, -M_PI / 4, cc, {0, 0})) <= 1e-9);
  CHECK(X.row(loose) == Eigen::RowVector2d(6, 5));
  CHECK(interp.frame(1).row(loose) == Eigen::RowVector2d(7, 5));
}

TEST_CASE("ARAP interpolation makes angles consistent through a vertex shared by two fans",
          "[interpolation]") {
  // Two squares touching at one corner (a bow tie); B turns one by 160°, the
  // other by 190° about that corner: raw angles 160° and −170°, consistent
  // ones 160° and 190°.
  const Mesh2 left = makeGrid(3, 3, -2, -2, 0, 0), right = makeGrid(3, 3, 0, 0, 2, 2);
  Mesh2 mesh = concatenate({left, right});
  // Weld the right square's corner (0, 0) (its vertex 0) onto the left's (its vertex 8).
  const int shared = 8, removed = left.vertexCount();
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int& v = mesh.triangles(f, k);
      if (v == removed)
        v = shared;
      else if (v > removed)
        --v;
    }
  Eigen::MatrixX2d vertices(mesh.vertexCount() - 1, 2);
  vertices << mesh.vertices.topRows(removed),
      mesh.vertices.bottomRows(mesh.vertexCount() - removed - 1);
  mesh.vertices = vertices;
  Eigen::MatrixX2d to = mesh.vertices;
  constexpr double kLeft = 160 * M_PI / 180, kRight = 190 * M_PI / 180;
  to.topRows(removed) = rigidMotion(mesh.vertices.topRows(removed), kLeft, {0, 0}, {0, 0});
  to.bottomRows(8) = rigidMotion(mesh.vertices.bottomRows(8), kRight, {0, 0}, {0, 0});
  const ArapInterpolator interp(mesh, mesh.vertices, to);
  REQUIRE(interp.componentCount() == 1);
  const int nfLeft = left.triangleCount();
  const double leftAngle = interp.angles()[0], rightAngle = interp.angles()[nfLeft];
  CHECK(rightAngle - leftAngle == Approx(kRight - kLeft));
  CHECK((interp.angles().head(nfLeft).array() - leftAngle).abs().maxCoeff() <= 1e-12);
  CHECK((interp.angles().tail(nfLeft).array() - rightAngle).abs().maxCoeff() <= 1e-12);
  const Eigen::MatrixX2d X = interp.frame(0.5);
  CHECK(invertedTriangles(mesh, X) == 0);
  // Each square stays rigid, the two turned by about 80° and 95°.
  CHECK(pairwiseDistortion(X.topRows(removed), mesh.vertices.topRows(removed)) <= 1e-9);
  CHECK(pairwiseDistortion(X.bottomRows(8), mesh.vertices.bottomRows(8)) <= 1e-9);
}

TEST_CASE("ARAP interpolation frames are identical from several threads", "[interpolation]") {
  const auto problem = test::barProblem(8);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  const ArapInterpolator interp(problem.mesh, problem.mesh.vertices,
                                deformer.solve(problem.targets));
  const std::vector<double> times = {0.1, 0.3, 0.6, 0.9};
  std::vector<Eigen::MatrixX2d> frames(times.size());
  std::vector<std::thread> threads;
  for (size_t k = 0; k < times.size(); ++k)
    threads.emplace_back([&, k] { frames[k] = interp.frame(times[k]); });
  for (auto& thread : threads) thread.join();
  for (size_t k = 0; k < times.size(); ++k) CHECK(frames[k] == interp.frame(times[k]));
}

TEST_CASE("ARAP interpolation rejects bad poses, anchors and times, naming them",
          "[interpolation]") {
  const Mesh2 mesh = makeGrid(3, 3, 0, 0, 2, 2);
  const Eigen::MatrixX2d pose = mesh.vertices;
  auto location = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const InvalidInput& e) {
      return e.location();
    }
    return "(nothing thrown)";
  };
  CHECK(location([&] { ArapInterpolator{mesh, Eigen::MatrixX2d::Zero(8, 2), pose}; }) == "from");
  CHECK(location([&] { ArapInterpolator{mesh, pose, Eigen::MatrixX2d::Zero(10, 2)}; }) == "to");
  Eigen::MatrixX2d nan = pose;
  nan(3, 1) = std::nan("");
  CHECK(location([&] { ArapInterpolator{mesh, nan, pose}; }) == "from/3");
  CHECK(location([&] { ArapInterpolator{mesh, pose, nan}; }) == "to/3");
  // Vertex 8 moved onto vertex 4 collapses triangles 6 (4, 5, 8) and 7 (4, 8, 7) in A.
  Eigen::MatrixX2d collapsed = pose;
  collapsed.row(8) = pose.row(4);
  CHECK(location([&] { ArapInterpolator{mesh, collapsed, pose}; }) == "triangles/6");
  // Degenerate or inverted in B is allowed.
  CHECK_NOTHROW(ArapInterpolator(mesh, pose, collapsed));
  ArapInterpolationOptions options;
  options.anchor = Anchor::Vertex;
  options.anchorVertex = 9;
  CHECK(location([&] { ArapInterpolator{mesh, pose, pose, options}; }) == "anchorVertex");
  Mesh2 loose = mesh;
  loose.vertices.conservativeResize(10, 2);
  loose.vertices.row(9) << 5, 5;
  Eigen::MatrixX2d loosePose = loose.vertices;
  CHECK(location([&] {
          ArapInterpolator{loose, loosePose, loosePose, options};
        }) == "anchorVertex");
  Mesh2 broken = mesh;
  broken.triangles(2, 1) = 42;
  CHECK(location([&] { ArapInterpolator{broken, pose, pose}; }) == "triangles/2/1");

  const ArapInterpolator interp(mesh, pose, pose);
  CHECK(location([&] { interp.frame(std::nan("")); }) == "t");
  CHECK(location([&] { interp.frame(INFINITY); }) == "t");
  CHECK_NOTHROW(interp.frame(-0.5));
  CHECK_NOTHROW(interp.frame(2.0));
  CHECK(location([&] { linearBlend(pose, Eigen::MatrixX2d::Zero(3, 2), 0.5); }) == "to");
  CHECK(location([&] { linearBlend(pose, nan, 0.5); }) == "to/3");
  CHECK(location([&] { linearBlend(pose, pose, std::nan("")); }) == "t");
}

TEST_CASE("ARAP interpolation reproduces the key poses of the 9,850-vertex bar",
          "[interpolation][slow]") {
  const auto problem = test::barProblem(50);
  const ArapDeformer deformer(problem.mesh, problem.pins);
  ArapSolveOptions solveOptions;
  solveOptions.maxIterations = 50;
  solveOptions.tolerance = 1e-6;  // a converged key pose
  const Eigen::MatrixX2d deformed = deformer.solve(problem.targets, solveOptions).vertices;
  REQUIRE(invertedTriangles(problem.mesh, deformed) == 0);
  const auto start = std::chrono::steady_clock::now();
  const ArapInterpolator interp(problem.mesh, problem.mesh.vertices, deformed);
  const auto built = std::chrono::steady_clock::now();
  const Eigen::MatrixX2d half = interp.frame(0.5);
  const auto solved = std::chrono::steady_clock::now();
  const double size = sizeOf(deformed);
  const double atA = maxDistance(interp.frame(0), problem.mesh.vertices) / size;
  const double atB = maxDistance(interp.frame(1), deformed) / size;
  // Below t = ½ the offset is solved from A, from ½ on from B: the two agree.
  const double across = maxDistance(interp.frame(std::nextafter(0.5, 0.0)), half) / size;
  // The inner corner at the pins is pinched so hard that the A→B rotations
  // wind once around a vertex there: no consistent choice of angles exists,
  // and triangles along the cut the propagation leaves invert in between.
  const int rigidInverted = invertedTriangles(problem.mesh, half);
  const int blendInverted =
      invertedTriangles(problem.mesh, linearBlend(problem.mesh.vertices, deformed, 0.5));
  using Ms = std::chrono::duration<double, std::milli>;
  std::printf(
      "bar 9,850: key poses reproduced to %.2g (A) and %.2g (B) of the bar's size, solves from "
      "A and from B agree to %.2g; precompute %.1f ms, frame %.2f ms; inverted at t = 0.5: ARAP "
      "%d, linear blend %d\n",
      atA, atB, across, Ms(built - start).count(), Ms(solved - built).count(), rigidInverted,
      blendInverted);
  CHECK(atA <= kKeyTolerance);
  CHECK(atB <= kKeyTolerance);
  CHECK(across <= kKeyTolerance);
  CHECK(rigidInverted <= blendInverted);
}

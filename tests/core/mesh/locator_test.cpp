#include <catch2/catch.hpp>
#include <random>

#include "core/mesh/locator.h"
#include "core/mesh/shapes.h"

using namespace deform;

TEST_CASE("Point location finds the containing triangle and its barycentric coordinates", "[locator]") {
  Mesh2 m = makeGrid(11, 6, 0, 0, 10, 5);
  const PointLocator locator(m);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(0, 10), y(0, 5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d p(x(rng), y(rng));
    const MeshLocation at = locator.locate(p);
    REQUIRE(at.inside);
    CHECK(at.barycentric.minCoeff() >= -1e-9);
    CHECK(at.barycentric.sum() == Approx(1.0));
    Eigen::Vector2d back = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) back += at.barycentric[k] * m.vertices.row(m.triangles(at.triangle, k)).transpose();
    CHECK((back - p).norm() <= 1e-12);
  }
}

TEST_CASE("Point location reports boundary points inside and far points outside", "[locator]") {
  Mesh2 m = makeGrid(3, 3, 0, 0, 1, 1);
  const PointLocator locator(m);
  CHECK(locator.locate({1.0, 0.5}).inside);
  CHECK(locator.locate({0.0, 0.0}).inside);
  const MeshLocation outside = locator.locate({1.5, 0.5});
  CHECK_FALSE(outside.inside);
  CHECK(outside.triangle >= 0);  // the nearest triangle, for extrapolation
  CHECK(outside.barycentric.minCoeff() < 0);
}

#include <catch2/catch.hpp>

#include "core/mesh/shapes.h"
#include "core/render/depth.h"

using namespace deform;

TEST_CASE("Each triangle takes the depth of the pin nearest its centroid", "[render]") {
  // A 5×2 strip from x = 0 to 4: pins at its two ends.
  const Mesh2 strip = makeGrid(5, 2, 0, 0, 4, 1);
  int left = -1, right = -1;
  for (int v = 0; v < strip.vertexCount(); ++v) {
    if (strip.vertices(v, 0) < 1e-9 && strip.vertices(v, 1) < 1e-9) left = v;
    if (strip.vertices(v, 0) > 4 - 1e-9 && strip.vertices(v, 1) < 1e-9) right = v;
  }
  REQUIRE(left >= 0);
  REQUIRE(right >= 0);
  const Eigen::VectorXd depth =
      triangleDepthFromPins(strip, vertexPins({left, right}), Eigen::Vector2d(-1.0, 2.5));
  REQUIRE(depth.size() == strip.triangleCount());
  for (int t = 0; t < strip.triangleCount(); ++t) {
    double cx = 0;
    for (int k = 0; k < 3; ++k) cx += strip.vertices(strip.triangles(t, k), 0) / 3;
    CHECK(depth[t] == (cx < 2 ? -1.0 : 2.5));
  }
  // Without pins every triangle is at depth 0.
  CHECK(triangleDepthFromPins(strip, {}, Eigen::VectorXd()).isZero());
}

#include <catch2/catch.hpp>

#include "core/base/errors.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"

using namespace deform;

namespace {
std::string failureLocation(const Mesh2& m, const MeshReport& r, const std::vector<PinSpec>& specs) {
  try {
    resolvePins(m, r, specs);
  } catch (const InvalidInput& e) {
    return e.location();
  }
  return "<accepted>";
}
}  // namespace

TEST_CASE("Pins resolve from vertex indices, and points to where they are", "[pins]") {
  Mesh2 m = makeGrid(5, 5, 0, 0, 4, 4);
  const MeshReport r = validateMesh(m);
  PinSpec byVertex, byPoint, onVertex;
  byVertex.vertex = 3;
  byPoint.point = Eigen::Vector2d(2.2, 0.9);
  onVertex.point = Eigen::Vector2d(2, 1);  // vertex 7
  const std::vector<MeshPin> pins = resolvePins(m, r, {byVertex, byPoint, onVertex});
  CHECK(pins[0] == MeshPin::atVertex(3));
  REQUIRE_FALSE(pins[1].isVertex());
  CHECK((pins[1].rest(m) - Eigen::Vector2d(2.2, 0.9)).norm() < 1e-14);
  CHECK(pins[2] == MeshPin::atVertex(7));
  // Handles still sit on vertices: the nearest one, (2, 1).
  CHECK(snapToVertex(m, r, byPoint, "0") == 7);
}

TEST_CASE("Bad pins are rejected naming the pin", "[pins]") {
  Mesh2 m = makeGrid(5, 5, 0, 0, 4, 4);
  const MeshReport r = validateMesh(m);
  PinSpec outside, outOfRange, first, same, nan;
  outside.point = Eigen::Vector2d(5, 5);
  outOfRange.vertex = 25;
  first.vertex = 6;
  same.point = Eigen::Vector2d(1, 1);  // vertex 6 again
  nan.point = Eigen::Vector2d(std::nan(""), 0);
  CHECK(failureLocation(m, r, {first, outside}) == "1/point");
  CHECK(failureLocation(m, r, {outOfRange}) == "0/vertex");
  CHECK(failureLocation(m, r, {first, same}) == "1");
  CHECK(failureLocation(m, r, {nan}) == "0/point");
  CHECK(failureLocation(m, r, {PinSpec{}}) == "0");
}

TEST_CASE("A handle's point snaps within its own component, not across a gap", "[pins]") {
  // Two strips whose facing edges are 0.1 apart.
  Mesh2 a = makeGrid(2, 2, 0, 0, 1, 1), b = makeGrid(2, 2, 1.1, 0, 3, 1);
  Mesh2 m;
  m.vertices.resize(8, 2);
  m.vertices << a.vertices, b.vertices;
  m.triangles.resize(4, 3);
  m.triangles << a.triangles, (b.triangles.array() + 4).matrix();
  const MeshReport r = validateMesh(m);
  PinSpec p;
  p.point = Eigen::Vector2d(0.99, 0.5);  // inside the left strip, 0.11 from the right one
  const int v = snapToVertex(m, r, p, "0");
  CHECK(r.vertexComponent[v] == r.vertexComponent[0]);
}

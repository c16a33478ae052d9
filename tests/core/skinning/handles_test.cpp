#include <catch2/catch.hpp>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "core/skinning/handles.h"

using namespace deform;

namespace {
HandleSpec point(double x, double y) {
  HandleSpec h;
  h.point = Eigen::Vector2d(x, y);
  return h;
}
HandleSpec bone(double x0, double y0, double x1, double y1) {
  HandleSpec h;
  h.type = HandleType::Bone;
  h.from = {x0, y0};
  h.to = {x1, y1};
  return h;
}
std::string failureLocation(const Mesh2& m, const MeshReport& r, const std::vector<HandleSpec>& specs) {
  try {
    resolveHandles(m, r, specs);
  } catch (const InvalidInput& e) {
    return e.location();
  }
  return "<accepted>";
}
}  // namespace

TEST_CASE("Point handles snap to a vertex, and bones hold the vertices along their segment", "[handles]") {
  Mesh2 m = makeGrid(11, 3, 0, 0, 10, 2);
  const MeshReport r = validateMesh(m);
  HandleSpec byVertex;
  byVertex.vertex = 0;
  const auto handles = resolveHandles(m, r, {byVertex, point(9.9, 0.1), bone(2, 1, 7, 1)});
  CHECK(handles[0].vertices == std::vector<int>{0});
  CHECK(handles[1].vertices == std::vector<int>{10});
  CHECK(handles[1].restFrom == Eigen::Vector2d(10, 0));
  // The bone runs along the middle row from x = 2 to 7: vertices 13 … 18.
  std::vector<int> held = handles[2].vertices;
  std::sort(held.begin(), held.end());
  CHECK(held == std::vector<int>{13, 14, 15, 16, 17, 18});
  CHECK(handles[2].restFrom == Eigen::Vector2d(2, 1));
  CHECK(handles[2].restTo == Eigen::Vector2d(7, 1));
}

TEST_CASE("Bad handles are rejected naming the handle", "[handles]") {
  Mesh2 m = makeGrid(11, 3, 0, 0, 10, 2);
  const MeshReport r = validateMesh(m);
  CHECK(failureLocation(m, r, {point(1, 1), point(20, 1)}) == "1/point");
  CHECK(failureLocation(m, r, {point(1, 1), point(1.1, 0.9)}) == "1");  // coincident
  CHECK(failureLocation(m, r, {bone(3, 1, 3, 1)}) == "0");              // zero length
  CHECK(failureLocation(m, r, {bone(3, 1, 30, 1)}) == "0/to");          // outside
  CHECK(failureLocation(m, r, {bone(2, 1, 6, 1), point(4, 1)}) == "1"); // on the bone
  HandleSpec outOfRange;
  outOfRange.vertex = 99;
  CHECK(failureLocation(m, r, {outOfRange}) == "0/vertex");
}

TEST_CASE("A bone that leaves the shape between its ends is rejected", "[handles]") {
  // A U: two legs joined at the bottom; a bone straight across the gap leaves the shape.
  Mesh2 grid = makeGrid(7, 5, 0, 0, 6, 4);
  std::vector<int> keep;
  for (int t = 0; t < grid.triangleCount(); ++t) {
    const Eigen::Vector2d c = (grid.vertices.row(grid.triangles(t, 0)) + grid.vertices.row(grid.triangles(t, 1)) +
                               grid.vertices.row(grid.triangles(t, 2))) / 3.0;
    if (!(c.x() > 2 && c.x() < 4 && c.y() > 1)) keep.push_back(t);
  }
  Mesh2 u;
  u.vertices = grid.vertices;
  u.triangles.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (size_t i = 0; i < keep.size(); ++i) u.triangles.row(i) = grid.triangles.row(keep[i]);
  const MeshReport r = validateMesh(u);
  CHECK(failureLocation(u, r, {bone(1, 3, 5, 3)}) == "0");
  CHECK(failureLocation(u, r, {bone(1, 3, 1, 0.5)}) == "<accepted>");
}

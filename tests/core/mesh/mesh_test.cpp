#include <catch2/catch.hpp>

#include "core/base/errors.h"
#include "core/mesh/mesh.h"
#include "core/mesh/shapes.h"

using namespace deform;

namespace {

Mesh2 square() {
  Mesh2 m;
  m.vertices.resize(4, 2);
  m.vertices << 0, 0, 1, 0, 1, 1, 0, 1;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  return m;
}

/// Runs validation and returns the location of the InvalidInput it throws.
std::string failureLocation(Mesh2 mesh) {
  try {
    validateMesh(mesh);
  } catch (const InvalidInput& e) {
    return e.location();
  }
  return "<accepted>";
}

}  // namespace

TEST_CASE("A valid square passes validation as one component", "[mesh]") {
  Mesh2 m = square();
  const MeshReport r = validateMesh(m);
  CHECK(r.componentCount == 1);
  CHECK(r.flippedComponents.empty());
  CHECK(r.unreferencedVertices.empty());
  CHECK(r.boundaryEdgeCount == 4);
}

TEST_CASE("A consistently clockwise mesh is flipped, not rejected", "[mesh]") {
  Mesh2 m = square();
  m.triangles.col(1).swap(m.triangles.col(2));
  const MeshReport r = validateMesh(m);
  REQUIRE(r.flippedComponents == std::vector<int>{0});
  for (int t = 0; t < m.triangleCount(); ++t) CHECK(signedArea(m, t) > 0);
}

TEST_CASE("Validation names the offending element", "[mesh]") {
  SECTION("index out of range") {
    Mesh2 m = square();
    m.triangles(1, 2) = 7;
    CHECK(failureLocation(m) == "triangles/1/2");
  }
  SECTION("negative index") {
    Mesh2 m = square();
    m.triangles(0, 0) = -1;
    CHECK(failureLocation(m) == "triangles/0/0");
  }
  SECTION("non-finite coordinate") {
    Mesh2 m = square();
    m.vertices(2, 1) = std::nan("");
    CHECK(failureLocation(m) == "vertices/2/1");
  }
  SECTION("repeated vertex in a triangle") {
    Mesh2 m = square();
    m.triangles.row(1) << 0, 2, 2;
    CHECK(failureLocation(m) == "triangles/1");
  }
  SECTION("zero-area triangle") {
    Mesh2 m = square();
    m.vertices.conservativeResize(5, 2);
    m.vertices.row(4) << 2, 0;
    m.triangles.conservativeResize(3, 3);
    m.triangles.row(2) << 0, 1, 4;  // collinear
    CHECK(failureLocation(m) == "triangles/2");
  }
  SECTION("a triangle whose area overflows a double") {
    // Finite coordinates whose products are infinite: the area would be NaN
    // (inf − inf) and pass the zero-area test.
    Mesh2 m = square();
    m.vertices.conservativeResize(7, 2);
    m.vertices.bottomRows(3) << 1e308, 3, 0, 1, 2, 1;
    m.triangles.conservativeResize(3, 3);
    m.triangles.row(2) << 4, 6, 5;
    CHECK(failureLocation(m) == "triangles/2");
    m.vertices.bottomRows(3) << 1e200, 0, 0, 1e200, 0, 0;  // an infinite area
    CHECK_THROWS_WITH(validateMesh(m), Catch::Contains("too large"));
  }
  SECTION("repeated triangle") {
    Mesh2 m = square();
    m.triangles.conservativeResize(3, 3);
    m.triangles.row(2) << 2, 0, 1;
    CHECK(failureLocation(m) == "triangles/2");
  }
  SECTION("edge shared by three triangles") {
    Mesh2 m = square();
    m.vertices.conservativeResize(5, 2);
    m.vertices.row(4) << 2, 2;
    m.triangles.conservativeResize(3, 3);
    m.triangles.row(2) << 2, 0, 4;  // a third triangle on edge (0, 2)
    CHECK(failureLocation(m).rfind("triangles/", 0) == 0);
  }
  SECTION("inconsistent orientation") {
    Mesh2 m = square();
    m.triangles.row(1) << 0, 3, 2;  // clockwise next to a counter-clockwise one
    CHECK(failureLocation(m) == "triangles/1");
  }
  SECTION("folded-over triangle") {
    Mesh2 m = makeGrid(3, 3, 0, 0, 2, 2);
    m.vertices.row(4) << 2.5, 2.5;  // centre vertex dragged past the corner
    CHECK(failureLocation(m).rfind("triangles/", 0) == 0);
  }
  SECTION("no triangles") {
    Mesh2 m = square();
    m.triangles.resize(0, 3);
    CHECK(failureLocation(m) == "triangles");
  }
}

TEST_CASE("Components and unreferenced vertices are reported", "[mesh]") {
  Mesh2 m = square();
  m.vertices.conservativeResize(8, 2);
  m.vertices.bottomRows(4) << 3, 0, 4, 0, 4, 1, 9, 9;  // a separate triangle and a lone vertex
  m.triangles.conservativeResize(3, 3);
  m.triangles.row(2) << 4, 5, 6;
  const MeshReport r = validateMesh(m);
  CHECK(r.componentCount == 2);
  CHECK(r.unreferencedVertices == std::vector<int>{7});
  CHECK(r.vertexComponent[7] == -1);
  CHECK(r.vertexComponent[0] != r.vertexComponent[4]);
}

TEST_CASE("The benchmark bar has the documented sizes", "[mesh]") {
  CHECK(makeBar(16).vertexCount() == 976);
  CHECK(makeBar(50).vertexCount() == 9850);
  Mesh2 bar = makeBar(16);
  CHECK(bar.vertices.row(bar.vertexCount() - 1).isApprox(Eigen::RowVector2d(4, 1)));
  const MeshReport r = validateMesh(bar);
  CHECK(r.flippedComponents.empty());
  CHECK(r.componentCount == 1);
}

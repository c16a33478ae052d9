#include <catch2/catch.hpp>
#include <cmath>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/mesh_io.h"
#include "tests/data_files.h"

using namespace deform;

TEST_CASE("OBJ: 2-D and constant-z vertices, slashed and negative indices, quads", "[io]") {
  const Mesh2 m = readObj(
      "# square\nv 0 0 5\nv 1 0 5\nv 1 1 5\nv 0 1 5\nvt 0 0\nf 1/1 2/2 3/3 4/4\n");
  REQUIRE(m.vertexCount() == 4);
  REQUIRE(m.triangleCount() == 2);
  CHECK(m.triangles.row(1) == Eigen::RowVector3i(0, 2, 3));
  const Mesh2 n = readObj("v 0 0\nv 1 0\nv 0 1\nf -3 -2 -1\n");
  CHECK(n.triangles.row(0) == Eigen::RowVector3i(0, 1, 2));
}

TEST_CASE("OBJ: non-planar, malformed and out-of-range input is rejected with its line", "[io]") {
  CHECK_THROWS_WITH(readObj("v 0 0 0\nv 1 0 1\n"), Catch::Contains("line 2") && Catch::Contains("planar"));
  CHECK_THROWS_WITH(readObj("v 0 x\n"), Catch::Contains("line 1"));
  CHECK_THROWS_WITH(readObj("v 0 0\nv 1 0\nv 0 1\nf 1 2 9\n"), Catch::Contains("line 4"));
  CHECK_THROWS_AS(readObj("# nothing\n"), InvalidInput);
}

TEST_CASE("OFF: counts, 2-D or 3-D vertices, polygons", "[io]") {
  const Mesh2 m = readOff("OFF\n# comment\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  CHECK(m.vertexCount() == 4);
  CHECK(m.triangleCount() == 2);
  CHECK_THROWS_WITH(readOff("OFF\n3 1 0\n0 0\n1 0\n"), Catch::Contains("vertices"));
  CHECK_THROWS_WITH(readOff("PLY\n"), Catch::Contains("OFF"));
}

TEST_CASE("OFF: out-of-range indices are quoted as written, up to the largest long", "[io]") {
  const std::string head = "OFF\n3 1 0\n0 0\n1 0\n0 1\n";
  CHECK_THROWS_WITH(readOff(head + "3 0 1 3\n"),
                    Catch::Contains("line 6") && Catch::Contains("vertex index 3 "));
  CHECK_THROWS_WITH(readOff(head + "3 0 1 9223372036854775807\n"),
                    Catch::Contains("line 6") && Catch::Contains("9223372036854775807"));
  CHECK_THROWS_WITH(readOff(head + "9223372036854775807 0 1 2\n"),
                    Catch::Contains("line 6") && Catch::Contains("n ≥ 3"));
}

TEST_CASE("OBJ writer round-trips through the reader", "[io]") {
  const Mesh2 m = readObj("v 0 0\nv 1 0\nv 0.25 1\nf 1 2 3\n");
  const Mesh2 back = readObj(writeObj(m));
  CHECK(back.vertices.isApprox(m.vertices));
  CHECK(back.triangles == m.triangles);
}

namespace {

constexpr double kPi = 3.14159265358979323846;

double meshArea(const Mesh2& m) {
  double area = 0;
  for (int t = 0; t < m.triangleCount(); ++t) area += signedArea(m, t);
  return area;
}

/// V − E + F, with E = (3F + boundary edges) / 2: 1 for a disk, 0 for a
/// domain with one hole.
int eulerCharacteristic(const Mesh2& m, const MeshReport& report) {
  const int edges = (3 * m.triangleCount() + report.boundaryEdgeCount) / 2;
  return m.vertexCount() - edges + m.triangleCount();
}

/// Area of the regular n-gon inscribed in a circle of radius r.
double inscribedArea(int n, double r) { return 0.5 * n * r * r * std::sin(2 * kPi / n); }

/// The meshes were made of exact polygons (bench/make_meshes.cpp) and cover
/// them exactly; the file's 17 significant digits keep that to rounding.
constexpr double kAreaRelativeTolerance = 1e-9;

Mesh2 dataMesh(const std::string& name) { return readObj(test::dataFile(name)); }

}  // namespace

TEST_CASE("The planar meshes of data/ load and validate with the shape they describe",
          "[io][data]") {
  SECTION("disk.obj: one disk, the unit circle's inscribed 128-gon") {
    Mesh2 m = dataMesh("disk.obj");
    CHECK(m.vertexCount() > 1000);
    const MeshReport r = validateMesh(m);
    CHECK(r.componentCount == 1);
    CHECK(r.flippedComponents.empty());
    CHECK(r.unreferencedVertices.empty());
    CHECK(eulerCharacteristic(m, r) == 1);
    CHECK(r.boundaryEdgeCount >= 128);
    CHECK(meshArea(m) == Approx(inscribedArea(128, 1)).epsilon(kAreaRelativeTolerance));
    CHECK(m.vertices.rowwise().norm().maxCoeff() <= 1 + 1e-12);
  }
  SECTION("bump-domain.obj: a square with a bump on top and one round hole") {
    Mesh2 m = dataMesh("bump-domain.obj");
    CHECK(m.vertexCount() > 1000);
    const MeshReport r = validateMesh(m);
    CHECK(r.componentCount == 1);
    CHECK(r.flippedComponents.empty());
    CHECK(r.unreferencedVertices.empty());
    CHECK(eulerCharacteristic(m, r) == 0);
    // [−1, 1]², plus half the inscribed 128-gon of radius 0.5, less the
    // inscribed 128-gon of radius 0.3.
    const double expected = 4 + inscribedArea(128, 0.5) / 2 - inscribedArea(128, 0.3);
    CHECK(meshArea(m) == Approx(expected).epsilon(kAreaRelativeTolerance));
    CHECK(m.vertices.col(0).minCoeff() == -1);
    CHECK(m.vertices.col(0).maxCoeff() == 1);
    CHECK(m.vertices.col(1).minCoeff() == -1);
    CHECK(m.vertices.col(1).maxCoeff() == Approx(1.5));
  }
}

#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>

#include "core/errors.h"
#include "core/mesh_io.h"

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

TEST_CASE("The shared planar meshes load and validate", "[io][data]") {
  for (const char* name : {"circle.obj", "bump-domain.obj"}) {
    std::ifstream in(std::string(DEFORM_SHARED_DATA) + "/" + name);
    if (!in) {
      WARN("shared data not found: " << name);
      continue;
    }
    std::stringstream text;
    text << in.rdbuf();
    Mesh2 m = readObj(text.str());
    CHECK(m.vertexCount() > 4000);
    const MeshReport r = validateMesh(m);
    CHECK(r.componentCount == 1);
  }
}

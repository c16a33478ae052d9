#include <catch2/catch.hpp>

#include "core/mesh/decimate.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/shapes.h"
#include "tests/core/test_support.h"
#include "tests/data_files.h"

using namespace deform;
using deform::test::totalArea;

TEST_CASE("Decimation keeps a valid mesh, its locked vertices and its outline", "[decimate]") {
  Mesh2 bar = makeBar(16);
  validateMesh(bar);
  const std::vector<int> locked = {0, 61, 975};
  CoarseMesh c = decimate(bar, locked, 200);
  CHECK(c.mesh.vertexCount() < bar.vertexCount() / 2);
  const MeshReport report = validateMesh(c.mesh);  // throws if not valid
  CHECK(report.componentCount == 1);
  CHECK(report.flippedComponents.empty());
  for (int v : locked) CHECK(std::find(c.fineVertex.begin(), c.fineVertex.end(), v) != c.fineVertex.end());
  for (size_t i = 0; i < c.fineVertex.size(); ++i)
    CHECK(c.mesh.vertices.row(i) == bar.vertices.row(c.fineVertex[i]));
  // A rectangle's straight sides allow boundary collapses but not its corners.
  CHECK(totalArea(c.mesh) == Approx(totalArea(bar)).epsilon(1e-12));
}

TEST_CASE("Decimation of the disk keeps its area within a percent", "[decimate][data]") {
  // data/disk.obj: a quality mesh of the unit disk (1,752 vertices, its
  // outline a 128-gon). The outline bends at every boundary vertex, so each
  // boundary collapse cuts off a sliver: down to an eighth of the vertices
  // (219 remain) the area falls by about 0.3%, well within the percent.
  Mesh2 disk = readObj(test::dataFile("disk.obj"));
  validateMesh(disk);
  CoarseMesh c = decimate(disk, {}, disk.vertexCount() / 8);
  CHECK(c.mesh.vertexCount() <= disk.vertexCount() / 4);
  CHECK_NOTHROW(validateMesh(c.mesh));
  CHECK(totalArea(c.mesh) == Approx(totalArea(disk)).epsilon(0.01));
}

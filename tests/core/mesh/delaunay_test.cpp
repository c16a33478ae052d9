#include "core/mesh/delaunay.h"

#include <catch2/catch.hpp>
#include <map>
#include <set>
#include <utility>

#include "core/mesh/cotangent.h"
#include "core/mesh/decimate.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/shapes.h"
#include "tests/core/test_support.h"
#include "tests/data_files.h"

using namespace deform;
using deform::test::invertedTriangles;
using deform::test::totalArea;

namespace {

using Edge = std::pair<int, int>;

Edge edge(int a, int b) { return a < b ? Edge{a, b} : Edge{b, a}; }

/// Per undirected edge, ½(cot α + cot β) over the triangles on it, and how
/// many triangles those are.
std::map<Edge, std::pair<double, int>> edgeWeights(const Mesh2& m) {
  const Eigen::MatrixX3d halfCot = halfCotangents(m);
  std::map<Edge, std::pair<double, int>> weights;
  for (int t = 0; t < m.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      auto& [weight, sides] =
          weights[edge(m.triangles(t, (k + 1) % 3), m.triangles(t, (k + 2) % 3))];
      weight += halfCot(t, k);
      ++sides;
    }
  return weights;
}

/// Interior edges whose cotangent weight is below −tolerance.
int negativeInteriorWeights(const Mesh2& m, double tolerance = 1e-9) {
  int count = 0;
  for (const auto& [e, weight] : edgeWeights(m))
    if (weight.second == 2 && weight.first < -tolerance) ++count;
  return count;
}

std::set<Edge> boundaryEdges(const Mesh2& m) {
  std::set<Edge> boundary;
  for (const auto& [e, weight] : edgeWeights(m))
    if (weight.second == 1) boundary.insert(e);
  return boundary;
}

}  // namespace

TEST_CASE("A rhombus split along its long diagonal is flipped to the short one", "[delaunay]") {
  Mesh2 m;
  m.vertices.resize(4, 2);
  m.vertices << -2, 0, 2, 0, 0, 0.5, 0, -0.5;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 1, 0, 3;  // both counter-clockwise, sharing 0–1
  validateMesh(m);
  REQUIRE(negativeInteriorWeights(m) == 1);
  CHECK(flipToDelaunay(m) == 1);
  CHECK_NOTHROW(validateMesh(m));
  CHECK(invertedTriangles(m, m.vertices) == 0);
  const auto weights = edgeWeights(m);
  CHECK(weights.count(edge(2, 3)) == 1);
  CHECK(weights.count(edge(0, 1)) == 0);
  CHECK(negativeInteriorWeights(m) == 0);
  CHECK(totalArea(m) == Approx(2.0).epsilon(1e-15));
  CHECK(flipToDelaunay(m) == 0);
}

TEST_CASE("A regular grid's cocircular squares are left as they are", "[delaunay]") {
  Mesh2 bar = makeBar(16);
  validateMesh(bar);
  const Eigen::MatrixX3i before = bar.triangles;
  CHECK(flipToDelaunay(bar) == 0);
  CHECK(bar.triangles == before);
}

TEST_CASE("Decimated meshes become Delaunay and keep their vertices, outline and area",
          "[delaunay][data]") {
  Mesh2 bar = makeBar(50);
  Mesh2 disk = readObj(test::dataFile("disk.obj"));
  for (Mesh2* fine : {&bar, &disk}) {
    validateMesh(*fine);
    CoarseMesh coarse = decimate(*fine, {}, fine->vertexCount() / 10);
    Mesh2 m = coarse.mesh;
    // Edge collapses leave edges whose opposite angles sum to more than π.
    REQUIRE(negativeInteriorWeights(m) > 0);
    const std::set<Edge> outline = boundaryEdges(m);
    const double before = totalArea(m);
    const int flips = flipToDelaunay(m);
    INFO(m.vertexCount() << " vertices, " << flips << " flips");
    CHECK(flips > 0);
    CHECK_NOTHROW(validateMesh(m));
    CHECK(m.vertices == coarse.mesh.vertices);
    CHECK(m.triangleCount() == coarse.mesh.triangleCount());
    CHECK(invertedTriangles(m, m.vertices) == 0);
    CHECK(boundaryEdges(m) == outline);
    CHECK(totalArea(m) == Approx(before).epsilon(1e-12));
    CHECK(negativeInteriorWeights(m) == 0);
    CHECK(flipToDelaunay(m) == 0);
  }
}

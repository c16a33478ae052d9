#include "core/mesh/reorder.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <random>
#include <set>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/shapes.h"

using namespace deform;

namespace {
/// The grid with its vertices numbered in a random order (as a mesher's
/// insertion order leaves them), its triangles shuffled.
Mesh2 scrambledGrid(int nx, int ny, unsigned seed) {
  const Mesh2 grid = makeGrid(nx, ny, 0, 0, nx - 1.0, ny - 1.0);
  std::mt19937 rng(seed);
  std::vector<int> renumber(grid.vertexCount());
  for (int v = 0; v < grid.vertexCount(); ++v) renumber[v] = v;
  std::shuffle(renumber.begin(), renumber.end(), rng);
  std::vector<int> order(grid.triangleCount());
  for (int t = 0; t < grid.triangleCount(); ++t) order[t] = t;
  std::shuffle(order.begin(), order.end(), rng);
  Mesh2 out;
  out.vertices.resize(grid.vertexCount(), 2);
  for (int v = 0; v < grid.vertexCount(); ++v) out.vertices.row(renumber[v]) = grid.vertices.row(v);
  out.triangles.resize(grid.triangleCount(), 3);
  for (int t = 0; t < grid.triangleCount(); ++t)
    for (int c = 0; c < 3; ++c) out.triangles(t, c) = renumber[grid.triangles(order[t], c)];
  return out;
}

/// The triangles as sets of corner positions, for comparing meshes up to numbering.
std::multiset<std::vector<double>> trianglesByPosition(const Mesh2& mesh) {
  std::multiset<std::vector<double>> out;
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    // The corners from the lowest position on, in the triangle's own order.
    std::vector<std::pair<double, double>> corners;
    for (int c = 0; c < 3; ++c)
      corners.emplace_back(mesh.vertices(mesh.triangles(t, c), 0),
                           mesh.vertices(mesh.triangles(t, c), 1));
    std::rotate(corners.begin(), std::min_element(corners.begin(), corners.end()), corners.end());
    std::vector<double> key;
    for (const auto& [x, y] : corners) key.insert(key.end(), {x, y});
    out.insert(key);
  }
  return out;
}

double meanEdgeSpan(const Mesh2& mesh) {
  double sum = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int c = 0; c < 3; ++c)
      sum += std::abs(mesh.triangles(t, c) - mesh.triangles(t, (c + 1) % 3));
  return sum / (3.0 * mesh.triangleCount());
}
}  // namespace

TEST_CASE("Spatial ordering renumbers a mesh without changing it", "[reorder]") {
  const Mesh2 scrambled = scrambledGrid(40, 30, 5);
  const Mesh2 ordered = spatiallyOrdered(scrambled);
  REQUIRE(ordered.vertexCount() == scrambled.vertexCount());
  REQUIRE(ordered.triangleCount() == scrambled.triangleCount());
  // The same vertices, and the same triangles with the same orientation.
  std::multiset<std::pair<double, double>> before, after;
  for (int v = 0; v < scrambled.vertexCount(); ++v) {
    before.emplace(scrambled.vertices(v, 0), scrambled.vertices(v, 1));
    after.emplace(ordered.vertices(v, 0), ordered.vertices(v, 1));
  }
  CHECK(before == after);
  CHECK(trianglesByPosition(ordered) == trianglesByPosition(scrambled));
  for (int t = 0; t < ordered.triangleCount(); ++t) CHECK(signedArea(ordered, t) > 0);
  // Triangles by their lowest vertex.
  for (int t = 1; t < ordered.triangleCount(); ++t)
    CHECK(ordered.triangles.row(t - 1).minCoeff() <= ordered.triangles.row(t).minCoeff());
}

TEST_CASE("Spatial ordering brings a scrambled mesh's neighbours together", "[reorder]") {
  const Mesh2 scrambled = scrambledGrid(100, 100, 6);
  const Mesh2 ordered = spatiallyOrdered(scrambled);
  // Scrambled, an edge spans a third of the vertices on average; along a
  // Hilbert curve a few grid rows at most.
  CHECK(meanEdgeSpan(scrambled) > 2000);
  CHECK(meanEdgeSpan(ordered) < 200);
  // Deterministic, and a second pass finds nothing to change.
  const Mesh2 again = spatiallyOrdered(ordered);
  CHECK(again.vertices == ordered.vertices);
  CHECK(again.triangles == ordered.triangles);
}

TEST_CASE("Spatial ordering keeps corner indices outside the mesh for validation to refuse",
          "[reorder]") {
  Mesh2 mesh = makeGrid(3, 3, 0, 0, 1, 1);
  mesh.triangles(0, 1) = 99;
  const Mesh2 ordered = spatiallyOrdered(mesh);
  CHECK((ordered.triangles.array() == 99).count() == 1);
  Mesh2 empty;
  CHECK(spatiallyOrdered(empty).vertexCount() == 0);
}

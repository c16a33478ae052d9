#include <catch2/catch.hpp>
#include <Eigen/SparseCore>
#include <algorithm>
#include <vector>

#include "core/mesh/cotangent.h"
#include "core/mesh/shapes.h"
#include "core/numeric/bisection.h"
#include "tests/core/test_support.h"

using namespace deform;
using deform::test::blockDiagonal;
using deform::test::pathMatrix;

namespace {
using SparseMatrix = Eigen::SparseMatrix<double>;

SparseMatrix lowerOf(const SparseMatrix& A) { return A.triangularView<Eigen::Lower>(); }

SparseMatrix gridLaplacian(int nx, int ny) {
  return cotangentLaplacian(makeGrid(nx, ny, 0, 0, nx - 1.0, ny - 1.0));
}

/// Checks that the bisection partitions the vertices and that no edge of
/// `graph` joins its halves.
void checkSeparates(const SymmetricRows& graph, const GraphBisection& bisection) {
  const int n = graph.size();
  std::vector<int> side(n, -1);
  const std::vector<int>* lists[3] = {&bisection.halves[0], &bisection.halves[1],
                                      &bisection.separator};
  for (int s = 0; s < 3; ++s) {
    CHECK(std::is_sorted(lists[s]->begin(), lists[s]->end()));
    for (const int v : *lists[s]) {
      REQUIRE(v >= 0);
      REQUIRE(v < n);
      CHECK(side[v] == -1);
      side[v] = s;
    }
  }
  CHECK(std::count(side.begin(), side.end(), -1) == 0);
  int crossing = 0;
  for (int v = 0; v < n; ++v)
    for (int p = graph.start[v]; p < graph.start[v + 1]; ++p)
      crossing += side[v] + side[graph.column[p]] == 1;  // one in each half
  CHECK(crossing == 0);
}
}  // namespace

TEST_CASE("The symmetric rows hold both triangles of the matrix", "[bisection]") {
  const SparseMatrix A = gridLaplacian(7, 5);
  const SymmetricRows rows = symmetricRows(lowerOf(A));
  REQUIRE(rows.size() == A.rows());
  SparseMatrix rebuilt(A.rows(), A.cols());
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < rows.size(); ++i) {
    entries.emplace_back(i, i, rows.diagonal[i]);
    CHECK(std::is_sorted(rows.column.begin() + rows.start[i],
                         rows.column.begin() + rows.start[i + 1]));
    for (int p = rows.start[i]; p < rows.start[i + 1]; ++p) {
      CHECK(rows.column[p] != i);
      entries.emplace_back(i, rows.column[p], rows.value[p]);
    }
  }
  rebuilt.setFromTriplets(entries.begin(), entries.end());
  CHECK((rebuilt - A).norm() == 0.0);
}

TEST_CASE("A grid is cut across its length by a separator about as long as it is wide",
          "[bisection]") {
  const int nx = 120, ny = 30;
  const SymmetricRows rows = symmetricRows(lowerOf(gridLaplacian(nx, ny)));
  const GraphBisection bisection = bisectGraph(rows);
  checkSeparates(rows, bisection);
  const auto size = [](const std::vector<int>& list) { return static_cast<int>(list.size()); };
  // A breadth-first front across the grid: at most one row and one column
  // of the triangulated grid.
  CHECK(size(bisection.separator) <= nx + ny);
  CHECK(size(bisection.separator) >= ny);
  for (const std::vector<int>& half : bisection.halves)
    CHECK(std::abs(size(half) - nx * ny / 2) <= size(bisection.separator));
}

TEST_CASE("The separator separates forests, chains and isolated vertices", "[bisection]") {
  const std::vector<std::pair<const char*, SparseMatrix>> graphs = {
      {"two grids", blockDiagonal({gridLaplacian(30, 20), gridLaplacian(25, 25)})},
      {"a path", pathMatrix(1001)},
      {"isolated vertices", blockDiagonal(std::vector<SparseMatrix>(40, pathMatrix(1)))},
      {"a grid, isolated vertices and a path",
       blockDiagonal({gridLaplacian(10, 10), pathMatrix(1), pathMatrix(1), pathMatrix(57)})},
  };
  for (const auto& [name, A] : graphs) {
    INFO(name);
    const SymmetricRows rows = symmetricRows(lowerOf(A));
    const GraphBisection bisection = bisectGraph(rows);
    checkSeparates(rows, bisection);
    CHECK_FALSE(bisection.separator.empty());
  }
  // A path is cut at its middle vertex.
  const GraphBisection path = bisectGraph(symmetricRows(lowerOf(pathMatrix(1001))));
  CHECK(path.separator == std::vector<int>{500});
  CHECK(path.halves[0].size() == 500);
  // Isolated vertices: the middle one, alone.
  const GraphBisection isolated = bisectGraph(
      symmetricRows(lowerOf(blockDiagonal(std::vector<SparseMatrix>(40, pathMatrix(1))))));
  CHECK(isolated.separator == std::vector<int>{20});
}

TEST_CASE("A graph of one vertex or none has no halves", "[bisection]") {
  const GraphBisection one = bisectGraph(symmetricRows(lowerOf(pathMatrix(1))));
  CHECK(one.halves[0].empty());
  CHECK(one.halves[1].empty());
  CHECK(one.separator == std::vector<int>{0});
  const GraphBisection none = bisectGraph(symmetricRows(SparseMatrix(0, 0)));
  CHECK(none.separator.empty());
}

#include "core/numeric/fixed_rows.h"

#include <Eigen/Dense>
#include <catch2/catch.hpp>
#include <random>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/shapes.h"

using namespace deform;

namespace {

/// Every third variable fixed, the others numbered in order.
std::vector<int> everyThirdFixed(int n, int& freeCount) {
  std::vector<int> freeIndex(n, -1);
  freeCount = 0;
  for (int v = 0; v < n; ++v)
    if (v % 3 != 0) freeIndex[v] = freeCount++;
  return freeIndex;
}

}  // namespace

TEST_CASE("A fixed-rows split holds Q's free block and its coupling to the fixed variables",
          "[solver]") {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(6, 5, 0, 0, 1, 1));
  const int n = static_cast<int>(L.rows());
  int nf = 0;
  const std::vector<int> freeIndex = everyThirdFixed(n, nf);
  const FixedRowsSplit split = splitFixedRows(L, freeIndex);
  REQUIRE(split.freeBlock.rows() == nf);
  REQUIRE(split.freeBlock.cols() == nf);
  REQUIRE(split.coupling.rows() == nf);
  REQUIRE(split.coupling.cols() == n);
  const Eigen::MatrixXd dense = L;
  const Eigen::MatrixXd ff = split.freeBlock, fk = split.coupling;
  for (int i = 0; i < n; ++i) {
    if (freeIndex[i] < 0) continue;
    for (int j = 0; j < n; ++j) {
      if (freeIndex[j] >= 0) {
        CHECK(ff(freeIndex[i], freeIndex[j]) == dense(i, j));
        CHECK(fk(freeIndex[i], j) == 0);
      } else {
        CHECK(fk(freeIndex[i], j) == dense(i, j));
      }
    }
  }
  CHECK_THROWS_AS(splitFixedRows(L, std::vector<int>(n - 1, 0)), InvalidInput);
}

TEST_CASE("A fixed-rows solve minimises the quadratic with the fixed values held", "[solver]") {
  // Harmonic interpolation: L x = 0 on the free rows with the fixed ones
  // given. The free values solve the whole system's free rows, and a linear
  // function (which the cotangent Laplacian reproduces) comes back exactly.
  const Mesh2 grid = makeGrid(9, 7, 0, 0, 2, 1);
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(grid);
  const int n = static_cast<int>(L.rows());
  std::vector<int> freeIndex(n, -1);
  int nf = 0;
  for (int v = 0; v < n; ++v) {
    const double x = grid.vertices(v, 0), y = grid.vertices(v, 1);
    const bool boundary = x < 1e-9 || x > 2 - 1e-9 || y < 1e-9 || y > 1 - 1e-9;
    if (!boundary) freeIndex[v] = nf++;
  }
  const FixedRowsSolver solver(L, freeIndex);
  REQUIRE(solver.freeCount() == nf);
  Eigen::MatrixX2d X(n, 2);
  for (int v = 0; v < n; ++v) {
    const double x = grid.vertices(v, 0), y = grid.vertices(v, 1);
    X.row(v) << 0.5 + 2 * x - y, -1 + 0.25 * x + 3 * y;
  }
  Eigen::MatrixX2d known = X;
  for (int v = 0; v < n; ++v)
    if (freeIndex[v] >= 0) known.row(v) << 1e3, -1e3;  // free rows are not read
  Eigen::MatrixX2d rhs = -(solver.coupling() * known);
  solver.solveInPlace(rhs);
  for (int v = 0; v < n; ++v)
    if (freeIndex[v] >= 0) {
      CHECK(rhs(freeIndex[v], 0) == Approx(X(v, 0)).margin(1e-12));
      CHECK(rhs(freeIndex[v], 1) == Approx(X(v, 1)).margin(1e-12));
    }
}

TEST_CASE("A fixed-rows solver refuses a free block that is not positive definite", "[solver]") {
  // Nothing fixed: the Laplacian's constant null space is left in.
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(4, 4, 0, 0, 1, 1));
  std::vector<int> freeIndex(L.rows());
  for (int v = 0; v < L.rows(); ++v) freeIndex[v] = v;
  CHECK_THROWS_AS(FixedRowsSolver(L, freeIndex), NumericalFailure);
}

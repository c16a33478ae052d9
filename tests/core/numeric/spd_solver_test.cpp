#include <catch2/catch.hpp>
#include <Eigen/SparseCholesky>
#include <random>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/shapes.h"
#include "core/numeric/spd_solver.h"

using namespace deform;

namespace {
/// The cotangent Laplacian of a grid with a diagonal shift: SPD.
Eigen::SparseMatrix<double> spdMatrix(int n) {
  Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(n, n, 0, 0, 1, 1));
  for (int i = 0; i < L.rows(); ++i) L.coeffRef(i, i) += 1e-2;
  return L;
}
}  // namespace

TEST_CASE("The SPD solver solves to rounding error for one and several right-hand sides", "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(30);
  const SpdSolver solver(A);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd B(A.rows(), 3);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = normal(rng);
  const Eigen::MatrixXd X = solver.solve(B);
  CHECK((A * X - B).norm() <= 1e-10 * B.norm());
  Eigen::MatrixX2d B2 = B.leftCols(2);
  solver.solveInPlace(B2);
  CHECK((B2 - X.leftCols(2)).norm() <= 1e-12 * X.norm());
  CHECK(solver.factorNonZeros() > 0);
  CHECK(!solver.ordering().empty());
}

TEST_CASE("The SPD solver matches Eigen's SimplicialLDLT", "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(20);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1, 1);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> reference(A);
  const Eigen::VectorXd expected = reference.solve(b);
  CHECK((SpdSolver(A).solve(b) - expected).norm() <= 1e-10 * expected.norm());
}

TEST_CASE("A singular matrix is reported as a numerical failure", "[solver]") {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(5, 5, 0, 0, 1, 1));
  CHECK_THROWS_AS(SpdSolver(L), NumericalFailure);
}

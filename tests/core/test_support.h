#pragma once
/// Shared fixtures for the core tests.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform::test {

/// The benchmark bar problem: left column held at rest, right column rotated
/// 90° counter-clockwise about (0, 0.5).
struct BarProblem {
  Mesh2 mesh;
  std::vector<int> pins;
  Eigen::MatrixX2d targets;
};
BarProblem barProblem(int ny);

/// p rotated by `angle` radians about `centre`, then translated by `shift`.
Eigen::MatrixX2d rigidMotion(const Eigen::MatrixX2d& p, double angle, const Eigen::Vector2d& centre,
                             const Eigen::Vector2d& shift);

/// The sum of the triangles' signed areas at rest.
double totalArea(const Mesh2& mesh);

/// Number of triangles of `mesh` whose signed area in `pose` is ≤ 0.
int invertedTriangles(const Mesh2& mesh, const Eigen::MatrixX2d& pose);

/// The block-diagonal matrix of `blocks`: for a sparse solver, an
/// elimination forest of several trees.
Eigen::SparseMatrix<double> blockDiagonal(const std::vector<Eigen::SparseMatrix<double>>& blocks);

/// The tridiagonal matrix of a path of n vertices, shifted to be positive
/// definite (2.01 on the diagonal, −1 beside it): a chain-shaped tree.
Eigen::SparseMatrix<double> pathMatrix(int n);

}  // namespace deform::test

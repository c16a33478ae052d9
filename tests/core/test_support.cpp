#include "test_support.h"

#include "core/mesh/shapes.h"

namespace deform::test {

BarProblem barProblem(int ny) {
  BarProblem problem{makeBar(ny), {}, {}};
  const int nx = 4 * (ny - 1) + 1;
  for (int j = 0; j < ny; ++j) problem.pins.push_back(j * nx);
  for (int j = 0; j < ny; ++j) problem.pins.push_back(j * nx + nx - 1);
  Eigen::MatrixX2d rest(problem.pins.size(), 2);
  for (size_t p = 0; p < problem.pins.size(); ++p) rest.row(p) = problem.mesh.vertices.row(problem.pins[p]);
  problem.targets = rest;
  const Eigen::MatrixX2d right = rest.bottomRows(ny);
  problem.targets.bottomRows(ny) = rigidMotion(right, M_PI / 2, {0, 0.5}, {0, 0});
  return problem;
}

Eigen::MatrixX2d rigidMotion(const Eigen::MatrixX2d& p, double angle, const Eigen::Vector2d& centre,
                             const Eigen::Vector2d& shift) {
  Eigen::Matrix2d R;
  R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  Eigen::MatrixX2d out = (p.rowwise() - centre.transpose()) * R.transpose();
  out.rowwise() += (centre + shift).transpose();
  return out;
}

double totalArea(const Mesh2& mesh) {
  double area = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) area += signedArea(mesh, t);
  return area;
}

int invertedTriangles(const Mesh2& mesh, const Eigen::MatrixX2d& pose) {
  int count = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    const Eigen::Vector2d a = pose.row(mesh.triangles(t, 0)), b = pose.row(mesh.triangles(t, 1)),
                          c = pose.row(mesh.triangles(t, 2));
    const Eigen::Vector2d e1 = b - a, e2 = c - a;
    if (e1.x() * e2.y() - e1.y() * e2.x() <= 0) ++count;
  }
  return count;
}

Eigen::SparseMatrix<double> blockDiagonal(const std::vector<Eigen::SparseMatrix<double>>& blocks) {
  std::vector<Eigen::Triplet<double>> entries;
  int offset = 0;
  for (const Eigen::SparseMatrix<double>& block : blocks) {
    for (int col = 0; col < block.outerSize(); ++col)
      for (Eigen::SparseMatrix<double>::InnerIterator it(block, col); it; ++it)
        entries.emplace_back(offset + it.row(), offset + col, it.value());
    offset += static_cast<int>(block.rows());
  }
  Eigen::SparseMatrix<double> A(offset, offset);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

Eigen::SparseMatrix<double> pathMatrix(int n) {
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < n; ++i) {
    entries.emplace_back(i, i, 2.01);
    if (i + 1 < n) {
      entries.emplace_back(i, i + 1, -1.0);
      entries.emplace_back(i + 1, i, -1.0);
    }
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

}  // namespace deform::test

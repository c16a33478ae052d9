#include "core/mesh/cotangent.h"

#include <vector>

namespace deform {

Eigen::MatrixX3d halfCotangents(const Mesh2& mesh) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  Eigen::MatrixX3d C(F.rows(), 3);
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d o = V.row(F(t, k));
      const Eigen::Vector2d a = V.row(F(t, (k + 1) % 3)) - o.transpose();
      const Eigen::Vector2d b = V.row(F(t, (k + 2) % 3)) - o.transpose();
      const double cross = a.x() * b.y() - a.y() * b.x();
      C(t, k) = 0.5 * a.dot(b) / std::abs(cross);
    }
  return C;
}

Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh) {
  const auto& F = mesh.triangles;
  const Eigen::MatrixX3d C = halfCotangents(mesh);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(F.rows() * 12);
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int i = F(t, (k + 1) % 3), j = F(t, (k + 2) % 3);
      const double w = C(t, k);
      entries.emplace_back(i, j, -w);
      entries.emplace_back(j, i, -w);
      entries.emplace_back(i, i, w);
      entries.emplace_back(j, j, w);
    }
  Eigen::SparseMatrix<double> L(mesh.vertexCount(), mesh.vertexCount());
  L.setFromTriplets(entries.begin(), entries.end());
  return L;
}

Eigen::VectorXd lumpedMass(const Mesh2& mesh) {
  Eigen::VectorXd M = Eigen::VectorXd::Zero(mesh.vertexCount());
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const Eigen::Vector2d e1 = V.row(F(t, 1)) - V.row(F(t, 0));
    const Eigen::Vector2d e2 = V.row(F(t, 2)) - V.row(F(t, 0));
    const double third = std::abs(e1.x() * e2.y() - e1.y() * e2.x()) / 6.0;
    for (int k = 0; k < 3; ++k) M[F(t, k)] += third;
  }
  return M;
}

}  // namespace deform

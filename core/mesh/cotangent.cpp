#include "core/mesh/cotangent.h"

#include <algorithm>
#include <vector>

#include "core/base/huge_pages.h"

namespace deform {

Eigen::MatrixX3d halfCotangents(const Mesh2& mesh) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  Eigen::MatrixX3d C(F.rows(), 3);
  adviseHugePages(C.data(), sizeof(double) * static_cast<std::size_t>(C.size()));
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

namespace {

/// Row indices of the cotangent Laplacian by column: column v holds the
/// corners of v's triangles (its edge neighbours and itself), ascending.
/// Fills outer (#V+1) and inner.
void laplacianPattern(const Mesh2& mesh, std::vector<int>& outer, std::vector<int>& inner) {
  const auto& F = mesh.triangles;
  const VertexTriangles incident(mesh);
  const int nv = mesh.vertexCount();
  outer.assign(nv + 1, 0);
  inner.clear();
  inner.reserve(incident.triangles.size() + nv);
  std::vector<int> corners;
  for (int v = 0; v < nv; ++v) {
    corners.clear();
    for (int p = incident.start[v]; p < incident.start[v + 1]; ++p)
      for (int k = 0; k < 3; ++k) corners.push_back(F(incident.triangles[p], k));
    std::sort(corners.begin(), corners.end());
    inner.insert(inner.end(), corners.begin(), std::unique(corners.begin(), corners.end()));
    outer[v + 1] = static_cast<int>(inner.size());
  }
}

}  // namespace

Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh) {
  return cotangentLaplacian(mesh, halfCotangents(mesh));
}

Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh, const Eigen::MatrixX3d& C) {
  const auto& F = mesh.triangles;
  std::vector<int> outer, inner;
  laplacianPattern(mesh, outer, inner);
  // Starting from −0 makes each sum that of its terms alone, −0 + x = x for
  // every x, so that the entries are bit for bit those of summing the terms
  // as triplets in this order (Eigen's setFromTriplets).
  const int nv = mesh.vertexCount();
  Eigen::SparseMatrix<double> L(nv, nv);
  L.resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
  adviseSparseHugePages(L, L.data().size());
  double* values = L.valuePtr();
  std::fill(values, values + inner.size(), -0.0);
  const auto slot = [&](int row, int col) {
    return std::lower_bound(inner.begin() + outer[col], inner.begin() + outer[col + 1], row) -
           inner.begin();
  };
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int i = F(t, (k + 1) % 3), j = F(t, (k + 2) % 3);
      const double w = C(t, k);
      values[slot(i, j)] += -w;
      values[slot(j, i)] += -w;
      values[slot(i, i)] += w;
      values[slot(j, j)] += w;
    }
  std::copy(outer.begin(), outer.end(), L.outerIndexPtr());
  std::copy(inner.begin(), inner.end(), L.innerIndexPtr());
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

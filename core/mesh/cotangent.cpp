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

/// The cotangent Laplacian's pattern, written into L: column v holds the
/// corners of v's triangles (its edge neighbours and itself), ascending.
/// Values are allocated, not set.
void laplacianPattern(const Mesh2& mesh, Eigen::SparseMatrix<double>& L) {
  const auto& F = mesh.triangles;
  const VertexTriangles incident(mesh);
  const int nv = mesh.vertexCount();
  // A column has at most itself and two more per triangle. Room for that
  // bound is only reserved: pages past the entries written are never touched.
  const auto bound = static_cast<Eigen::Index>(nv + 2 * incident.triangles.size());
  L.resize(nv, nv);
  L.resizeNonZeros(bound);
  adviseSparseHugePages(L, bound);
  int* outer = L.outerIndexPtr();
  int* inner = L.innerIndexPtr();
  outer[0] = 0;
  std::vector<int> corners;
  for (int v = 0; v < nv; ++v) {
    corners.clear();
    for (int p = incident.start[v]; p < incident.start[v + 1]; ++p)
      for (int k = 0; k < 3; ++k) corners.push_back(F(incident.triangles[p], k));
    std::sort(corners.begin(), corners.end());
    const auto end = std::unique(corners.begin(), corners.end());
    std::copy(corners.begin(), end, inner + outer[v]);
    outer[v + 1] = outer[v] + static_cast<int>(end - corners.begin());
  }
  L.resizeNonZeros(outer[nv]);  // keeps the allocation
}

}  // namespace

Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh) {
  return cotangentLaplacian(mesh, halfCotangents(mesh));
}

Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh, const Eigen::MatrixX3d& C) {
  const auto& F = mesh.triangles;
  Eigen::SparseMatrix<double> L;
  laplacianPattern(mesh, L);
  const int* outer = L.outerIndexPtr();
  const int* inner = L.innerIndexPtr();
  // Starting from −0 makes each sum that of its terms alone, −0 + x = x for
  // every x, so that the entries are bit for bit those of summing the terms
  // as triplets in this order (Eigen's setFromTriplets).
  double* values = L.valuePtr();
  std::fill(values, values + L.nonZeros(), -0.0);
  const auto slot = [&](int row, int col) {
    return std::lower_bound(inner + outer[col], inner + outer[col + 1], row) - inner;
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

#include "core/mesh/locator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace deform {
namespace {

constexpr double kInsideTolerance = 1e-9;

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

Eigen::Vector3d barycentric(const Mesh2& mesh, int t, const Eigen::Vector2d& p) {
  const Eigen::Vector2d a = mesh.vertices.row(mesh.triangles(t, 0)), b = mesh.vertices.row(mesh.triangles(t, 1)),
                        c = mesh.vertices.row(mesh.triangles(t, 2));
  const double area2 = cross(b - a, c - a);
  if (area2 == 0) return Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  const double l0 = cross(b - p, c - p) / area2, l1 = cross(c - p, a - p) / area2;
  return {l0, l1, 1.0 - l0 - l1};
}

}  // namespace

PointLocator::PointLocator(const Mesh2& mesh) : mesh_(mesh) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  if (F.rows() == 0) return;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(V.row(F(t, k)).transpose());
      hi = hi.cwiseMax(V.row(F(t, k)).transpose());
    }
  // About one triangle per bucket.
  const Eigen::Vector2d extent = (hi - lo).cwiseMax(1e-300);
  cell_ = std::sqrt(extent.x() * extent.y() / static_cast<double>(F.rows()));
  if (!(cell_ > 0)) cell_ = std::max(extent.x(), extent.y());
  nx_ = std::max(1, std::min(4096, static_cast<int>(std::ceil(extent.x() / cell_))));
  ny_ = std::max(1, std::min(4096, static_cast<int>(std::ceil(extent.y() / cell_))));
  cell_ = std::max(extent.x() / nx_, extent.y() / ny_);
  origin_ = lo;
  const auto cellOf = [&](double v, double o, int n) {
    return std::clamp(static_cast<int>((v - o) / cell_), 0, n - 1);
  };
  std::vector<std::array<int, 4>> boxes(F.rows());
  start_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    for (int k = 0; k < 3; ++k) {
      x0 = std::min(x0, V(F(t, k), 0));
      x1 = std::max(x1, V(F(t, k), 0));
      y0 = std::min(y0, V(F(t, k), 1));
      y1 = std::max(y1, V(F(t, k), 1));
    }
    boxes[t] = {cellOf(x0, lo.x(), nx_), cellOf(y0, lo.y(), ny_), cellOf(x1, lo.x(), nx_), cellOf(y1, lo.y(), ny_)};
    for (int cy = boxes[t][1]; cy <= boxes[t][3]; ++cy)
      for (int cx = boxes[t][0]; cx <= boxes[t][2]; ++cx) ++start_[cy * nx_ + cx + 1];
  }
  for (size_t i = 1; i < start_.size(); ++i) start_[i] += start_[i - 1];
  triangles_.resize(start_.back());
  std::vector<int> fill(start_.begin(), start_.end() - 1);
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int cy = boxes[t][1]; cy <= boxes[t][3]; ++cy)
      for (int cx = boxes[t][0]; cx <= boxes[t][2]; ++cx) triangles_[fill[cy * nx_ + cx]++] = static_cast<int>(t);
}

MeshLocation PointLocator::bestIn(int cx, int cy, const Eigen::Vector2d& p, MeshLocation best, double& score) const {
  const int bucket = cy * nx_ + cx;
  for (int i = start_[bucket]; i < start_[bucket + 1]; ++i) {
    const int t = triangles_[i];
    const Eigen::Vector3d l = barycentric(mesh_, t, p);
    const double worst = l.minCoeff();
    if (worst > score) {
      score = worst;
      best = {t, l, worst >= -kInsideTolerance};
    }
  }
  return best;
}

MeshLocation PointLocator::locate(const Eigen::Vector2d& p) const {
  MeshLocation best;
  if (nx_ == 0) return best;
  double score = -std::numeric_limits<double>::infinity();
  const int cx = std::clamp(static_cast<int>(std::floor((p.x() - origin_.x()) / cell_)), 0, nx_ - 1);
  const int cy = std::clamp(static_cast<int>(std::floor((p.y() - origin_.y()) / cell_)), 0, ny_ - 1);
  // Rings of buckets around p until a containing triangle is found, or until
  // a ring after the first non-empty one has been searched.
  bool found = false;
  for (int ring = 0; ring <= std::max(nx_, ny_); ++ring) {
    for (int y = cy - ring; y <= cy + ring; ++y)
      for (int x = cx - ring; x <= cx + ring; ++x) {
        if (x < 0 || y < 0 || x >= nx_ || y >= ny_) continue;
        if (std::max(std::abs(x - cx), std::abs(y - cy)) != ring) continue;
        best = bestIn(x, y, p, best, score);
      }
    if (best.inside) return best;
    if (best.triangle >= 0) {
      if (found) return best;
      found = true;
    }
  }
  return best;
}

}  // namespace deform

#pragma once
/// Pieces shared by the project's rasterizers (heatmap.cpp, raster.cpp):
/// row bucketing, edge functions, segment distance, markers and the check of
/// a mesh that is about to be drawn. Internal to the render library.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "core/base/errors.h"
#include "core/mesh/mesh.h"

namespace deform::raster {

/// Items grouped by the pixel rows they touch (compressed rows): the items of
/// row j are items[start[j] .. start[j+1]), in the order they were visited.
struct RowBuckets {
  std::vector<int> start;
  std::vector<int> items;
};

/// Buckets the items of `order`; `rowsOf(k)` gives the inclusive row range
/// item k touches (may be empty or outside [0, rows)).
/// O(#items + total rows touched).
template <class RowsOf>
RowBuckets bucketByRow(int rows, const std::vector<int>& order, const RowsOf& rowsOf) {
  RowBuckets buckets;
  buckets.start.assign(rows + 1, 0);
  const auto clamped = [&](int k) {
    auto [first, last] = rowsOf(k);
    return std::pair<int, int>(std::max(first, 0), std::min(last, rows - 1));
  };
  for (int k : order) {
    const auto [first, last] = clamped(k);
    for (int j = first; j <= last; ++j) ++buckets.start[j + 1];
  }
  for (int j = 0; j < rows; ++j) buckets.start[j + 1] += buckets.start[j];
  buckets.items.resize(buckets.start[rows]);
  std::vector<int> next(buckets.start.begin(), buckets.start.end() - 1);
  for (int k : order) {
    const auto [first, last] = clamped(k);
    for (int j = first; j <= last; ++j) buckets.items[next[j]++] = k;
  }
  return buckets;
}

/// 0, 1, …, n − 1: every item, in index order.
std::vector<int> allIndices(int n);

/// Each edge of the triangles once, as (smaller, larger) vertex index, in
/// increasing order. O(#F + #V).
std::vector<std::pair<int, int>> uniqueEdges(const Mesh2& mesh);

/// Edges (vertex index pairs, drawn between their `pixel` positions)
/// bucketed by the rows within `reach` of them.
RowBuckets bucketEdgesByRow(int rows, const std::vector<std::pair<int, int>>& edges,
                            const std::vector<Eigen::Vector2d>& pixel, double reach);

/// Checks the markers and segments drawn over a shape.
/// @throws InvalidInput ("markers/k", "segments/k") on a non-finite point
void checkOverlays(const std::vector<Eigen::Vector2d>& markers,
                   const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& segments);

/// Cross product of (q - p) and (r - p): twice the signed area of p, q, r.
/// Swapping q and r negates it exactly, so the two triangles of a shared
/// edge see exactly opposite values there.
inline double edgeFunction(const Eigen::Vector2d& p, const Eigen::Vector2d& q,
                           const Eigen::Vector2d& r) {
  return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
}

/// Distance from p to the segment [a, b].
inline double segmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double length2 = d.squaredNorm();
  const double t = length2 > 0 ? std::clamp((p - a).dot(d) / length2, 0.0, 1.0) : 0.0;
  return (a + t * d - p).norm();
}

/// A mark over a picture, in pixels: a dark core of radius `inner` inside a
/// white casing of radius `outer` around the segment [a, b] (a dot in a ring
/// when a = b).
struct Capsule {
  Eigen::Vector2d a, b;
  double outer = 0, inner = 0;
};

/// The capsules of point markers (dot radius about 1.1% of the picture's
/// larger side, at least 3.5 px) and of segments (thinner), segments first
/// so that the markers at their ends are drawn over them.
inline std::vector<Capsule> markCapsules(
    const std::vector<Eigen::Vector2d>& points,
    const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& segments, double markerRadius) {
  const double pointCore = markerRadius - std::max(1.5, 0.3 * markerRadius);
  const double segmentRadius = std::max(2.5, 0.6 * markerRadius);
  const double segmentCore = segmentRadius - std::max(1.2, 0.45 * segmentRadius);
  std::vector<Capsule> capsules;
  for (const auto& [a, b] : segments) capsules.push_back({a, b, segmentRadius, segmentCore});
  for (const Eigen::Vector2d& p : points) capsules.push_back({p, p, markerRadius, pointCore});
  return capsules;
}

/// Calls visit(i, d) for the pixels i of the row whose centres are at height
/// yc (0 ≤ i < width) that lie within `reach` of the segment [a, b], with d
/// the distance of the pixel centre from it. Only the columns the segment
/// crosses within reach of the row are visited. O(columns visited).
template <class Visit>
void forSegmentRow(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double yc, double reach,
                   int width, const Visit& visit) {
  if (yc < std::min(a.y(), b.y()) - reach || yc > std::max(a.y(), b.y()) + reach) return;
  double x0 = std::min(a.x(), b.x()), x1 = std::max(a.x(), b.x());
  if (std::abs(b.y() - a.y()) > 1e-9) {
    const double t0 = std::clamp((yc - reach - a.y()) / (b.y() - a.y()), 0.0, 1.0);
    const double t1 = std::clamp((yc + reach - a.y()) / (b.y() - a.y()), 0.0, 1.0);
    const double xa = a.x() + t0 * (b.x() - a.x()), xb = a.x() + t1 * (b.x() - a.x());
    x0 = std::min(xa, xb);
    x1 = std::max(xa, xb);
  }
  // Clamped before conversion: a segment may lie far outside the picture.
  const int first =
      static_cast<int>(std::clamp(std::floor(x0 - reach), 0.0, static_cast<double>(width)));
  const int last = static_cast<int>(std::clamp(std::floor(x1 + reach), -1.0, width - 1.0));
  for (int i = first; i <= last; ++i) visit(i, segmentDistance(Eigen::Vector2d(i + 0.5, yc), a, b));
}

/// Calls paint(i, casing, core) for the pixels i of row j (0 ≤ i < width)
/// that the capsule touches, with the coverage in [0, 1] of its casing and
/// of its core, anti-aliased by the distance of the pixel centre from the
/// segment. O(pixels touched).
template <class Paint>
void paintCapsuleRow(const Capsule& c, int j, int width, const Paint& paint) {
  forSegmentRow(c.a, c.b, j + 0.5, c.outer + 1, width, [&](int i, double d) {
    const double casing = std::clamp(c.outer + 0.5 - d, 0.0, 1.0);
    if (casing > 0)
      paint(i, static_cast<float>(casing),
            static_cast<float>(std::clamp(c.inner + 0.5 - d, 0.0, 1.0)));
  });
}

/// Checks that a mesh to be drawn has triangles, indices in range and finite
/// vertices. @throws InvalidInput ("mesh", "mesh/triangles/t/k", "mesh/vertices/v")
inline void checkDrawable(const Mesh2& mesh) {
  if (mesh.triangleCount() == 0) throw InvalidInput("the mesh has no triangles", "mesh");
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles(t, k);
      if (v < 0 || v >= mesh.vertexCount())
        throw InvalidInput("vertex index " + std::to_string(v) + " is out of range",
                           "mesh/triangles/" + std::to_string(t) + "/" + std::to_string(k));
      if (!mesh.vertices.row(v).allFinite())
        throw InvalidInput("vertex " + std::to_string(v) + " is not finite",
                           "mesh/vertices/" + std::to_string(v));
    }
}

}  // namespace deform::raster

#pragma once
/// Point location in a planar triangle mesh through a uniform grid of buckets.

#include <Eigen/Core>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

/// Where a point lies relative to a mesh: a triangle and the point's
/// barycentric coordinates in it (all ≥ 0 inside; some < 0 when the point is
/// outside and the triangle is merely the closest one found).
struct MeshLocation {
  int triangle = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
  bool inside = false;
};

/// Buckets the triangles of a mesh by bounding box so that locating a point
/// costs O(1) triangles on a well-shaped mesh. Immutable; holds a reference
/// to the mesh, which must outlive it.
class PointLocator {
 public:
  explicit PointLocator(const Mesh2& mesh);

  /// The triangle containing p (boundary included, with a small relative
  /// tolerance); when none does, the triangle whose barycentric coordinates
  /// are least negative among those in the nearest non-empty buckets, with
  /// inside = false. triangle = −1 only for a mesh without triangles.
  MeshLocation locate(const Eigen::Vector2d& p) const;

 private:
  MeshLocation bestIn(int cx, int cy, const Eigen::Vector2d& p, MeshLocation best, double& score) const;

  const Mesh2& mesh_;
  Eigen::Vector2d origin_;
  double cell_ = 1;
  int nx_ = 0, ny_ = 0;
  std::vector<int> start_, triangles_;  // bucket → triangles, compressed
};

}  // namespace deform

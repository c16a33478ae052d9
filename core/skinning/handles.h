#pragma once
/// Skinning handles: points and bones, and the vertices each one holds.

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

enum class HandleType { Point, Bone };

/// A handle as a client names it.
/// Point: exactly one of `vertex` or `point`. Bone: `from` and `to`, two
/// points inside the shape.
struct HandleSpec {
  HandleType type = HandleType::Point;
  std::optional<int> vertex;
  std::optional<Eigen::Vector2d> point;
  Eigen::Vector2d from = Eigen::Vector2d::Zero(), to = Eigen::Vector2d::Zero();
};

/// A resolved handle.
struct Handle {
  HandleType type = HandleType::Point;
  /// The vertices whose weight is fixed to 1 for this handle (and 0 for the
  /// others): the snapped vertex of a point; for a bone, every vertex within
  /// half the mesh's mean edge length of the segment (always including the
  /// vertices nearest its two ends).
  std::vector<int> vertices;
  /// Rest position of a point handle (its vertex), or of a bone's `from` end.
  Eigen::Vector2d restFrom = Eigen::Vector2d::Zero();
  /// Rest position of a bone's `to` end (equal to restFrom for a point).
  Eigen::Vector2d restTo = Eigen::Vector2d::Zero();
};

/// Resolves handles on a validated mesh.
/// @throws InvalidInput with location "i/vertex", "i/point", "i/from", "i/to"
///         (out of range, outside the shape, not finite), "i" (a bone of zero
///         length, a bone leaving the shape, or a handle sharing a vertex with
///         an earlier one: coincident handles)
std::vector<Handle> resolveHandles(const Mesh2& mesh, const MeshReport& report,
                                   const std::vector<HandleSpec>& specs);

}  // namespace deform

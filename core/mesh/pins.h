#pragma once
/// Pins: the vertices a user holds, given by index or by a point on the shape.

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

/// One pin as a client names it: exactly one of `vertex` or `point` is set.
struct PinSpec {
  std::optional<int> vertex;
  std::optional<Eigen::Vector2d> point;
};

/// Resolves pins to distinct vertex indices.
///
/// A point must lie inside the shape (in some triangle); it snaps to the
/// nearest vertex of the component containing it.
/// @param mesh    validated mesh
/// @param report  its validation report (components)
/// @param specs   #P pins
/// @return #P vertex indices, in the order given
/// @throws InvalidInput with location "i/vertex" (out of range or unreferenced),
///         "i/point" (outside the shape, not finite) or "i" (two pins on one vertex)
std::vector<int> resolvePins(const Mesh2& mesh, const MeshReport& report,
                             const std::vector<PinSpec>& specs);

}  // namespace deform

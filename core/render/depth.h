#pragma once
/// Drawing order of a shape's triangles where it overlaps itself.

#include <Eigen/Core>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"

namespace deform {

/// Per-triangle depths from per-pin depths: each triangle takes the depth of
/// the pin nearest (in the rest pose) to its centroid; all 0 without pins.
/// O(#F·#P).
/// @param pins  #P pins (vertices or points), matching pinDepth
Eigen::VectorXd triangleDepthFromPins(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                      const Eigen::VectorXd& pinDepth);

}  // namespace deform

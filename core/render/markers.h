#pragma once
/// Where overlays are drawn: the vertices that stand for points a client
/// named (the ends of a bone handle) on a shape.

#include <Eigen/Core>
#include <vector>

namespace deform {

/// The candidate vertex nearest a point, by Euclidean distance; the first
/// candidate in the list wins a tie. O(#candidates).
/// @param positions   #V×2 positions the distance is measured at (rest)
/// @param candidates  non-empty list of vertex indices into positions
/// @param point       the point, in the units of `positions`
/// @return an element of `candidates`
/// @throws InvalidInput ("candidates") when the list is empty or an index is
///         out of range
int nearestVertex(const Eigen::MatrixX2d& positions, const std::vector<int>& candidates,
                  const Eigen::Vector2d& point);

}  // namespace deform

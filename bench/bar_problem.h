#pragma once
/// The benchmark problem: the bar of core/mesh/shapes.h with its left column held
/// at rest and its right column swung about (0, 0.5).

#include <Eigen/Core>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform::bench {

/// The benchmark's swing: the right column turned 90° counter-clockwise.
constexpr double kSwingDegrees = 90;

struct BarProblem {
  int ny = 0;
  Mesh2 mesh;
  /// #P pinned vertices: the left column (bottom to top), then the right one.
  std::vector<int> pins;
  /// #P×2 targets: the left column at rest, the right one swung by kSwingDegrees.
  Eigen::MatrixX2d targets;
};

/// The bar with `ny` rows (ny·(4(ny−1)+1) vertices) and its pins.
/// @throws InvalidInput if ny < 2
BarProblem makeBarProblem(int ny);

/// Pin targets with the right column turned by `degrees` counter-clockwise
/// about (0, 0.5) and the left column at rest.
Eigen::MatrixX2d swungTargets(const BarProblem& problem, double degrees);

/// Free vertices (those not pinned), ascending, and the inverse map:
/// freeIndex[v] = position of v in the list, or −1 for a pin.
struct FreeBlock {
  std::vector<int> vertices;
  std::vector<int> freeIndex;
};
FreeBlock freeBlock(const BarProblem& problem);

/// Number of triangles of `mesh` with non-positive signed area in `pose` (#V×2).
int invertedTriangles(const Mesh2& mesh, const Eigen::MatrixX2d& pose);

}  // namespace deform::bench

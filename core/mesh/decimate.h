#pragma once
/// Mesh coarsening by edge collapse, for multi-resolution solves.

#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

/// A coarse version of a mesh and how it relates to the fine one.
struct CoarseMesh {
  Mesh2 mesh;
  /// #coarse vertices: the fine vertex each coarse vertex is (coarse vertices
  /// are a subset of the fine ones, at their rest positions).
  std::vector<int> fineVertex;
};

/// Coarsens a validated mesh by collapsing its shortest edges first, keeping
/// every component's topology and boundary: a collapse is taken only when the
/// link condition holds, no triangle flips or becomes much thinner, boundary
/// vertices move only along nearly straight stretches of the boundary, and
/// locked vertices never move.
/// O(#F log #F).
/// @param mesh            validated, counter-clockwise mesh
/// @param locked          vertices that must survive (e.g. pins)
/// @param targetVertices  stop once this few vertices remain (or no collapse is legal)
CoarseMesh decimate(const Mesh2& mesh, const std::vector<int>& locked, int targetVertices);

}  // namespace deform

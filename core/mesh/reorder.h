#pragma once
/// Renumbering a mesh so that neighbours lie near each other in memory.

#include "core/mesh/mesh.h"

namespace deform {

/// The same mesh with its vertices numbered along a Hilbert curve over its
/// bounding box (2¹⁶ cells a side; ties by the old number) and its
/// triangles sorted by their lowest new vertex (ties by the old order),
/// each keeping its corners' order, so its orientation. A mesher's output
/// numbered as it was generated (a Delaunay refinement's insertion order)
/// scatters every vertex's neighbours across the arrays: on a
/// million-vertex cut-out that made assembling the Laplacian 3× and the
/// whole ARAP precomputation 1.5× slower. Deterministic; O(#V log #V +
/// #F log #F).
/// @param mesh  any mesh (non-finite positions are placed at the curve's start)
Mesh2 spatiallyOrdered(const Mesh2& mesh);

}  // namespace deform

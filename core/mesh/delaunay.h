#pragma once
/// Edge flips that make a planar mesh Delaunay.

#include "core/mesh/mesh.h"

namespace deform {

/// Flips interior edges of a validated, counter-clockwise mesh until every
/// one is locally Delaunay (the two angles opposite it sum to at most π),
/// by Lawson's algorithm. The vertices, the boundary edges and the region
/// the triangles cover stay as they are; only the interior edges change.
/// Every interior cotangent weight of the result, ½(cot α + cot β), is then
/// non-negative, so its cotangent Laplacian has no positive off-diagonal
/// entry off the boundary. A flip that would repeat an edge the mesh already
/// has is skipped (a guard: in a planar triangulation the test never asks
/// for one).
/// O(#F) flips in practice, each O(1) on average.
/// @return the number of flips made
int flipToDelaunay(Mesh2& mesh);

}  // namespace deform

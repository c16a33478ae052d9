#pragma once
/// Quality triangle meshes of polygons with holes (CGAL's 2-D Delaunay
/// mesher, GPL-3.0-or-later; kept to cgal_mesher.cpp and the deform_cutout
/// library).

#include <vector>

#include "core/cutout/cutout.h"
#include "core/mesh/mesh.h"

namespace deform {

struct MeshingOptions {
  /// Largest triangle area in square pixels (the density knob), > 0. Every
  /// edge, boundary edges included, is at most the side of an equilateral
  /// triangle of this area, √(4·maxArea/√3) (12.2 px for 64 px²), so no
  /// triangle exceeds it; most are a good deal smaller.
  double maxArea = 64;
  /// Smallest angle of any triangle, in degrees, in (0, 30]. Ruppert-type
  /// refinement is proven to terminate only up to about 20.7°; above it,
  /// refinement is stopped after maxVertices and reported as a failure.
  double minAngleDegrees = 25;
  /// Refinement stops with NumericalFailure beyond this many vertices
  /// (≥ 3): a guard against a bound the mesher cannot meet.
  int maxVertices = 2'000'000;
};

/// Constrained Delaunay triangulation of the polygons, refined (Delaunay
/// refinement with Shewchuk's off-centres, CGAL's Delaunay_mesher_2) until
/// every triangle has its smallest angle ≥ minAngleDegrees and its longest
/// edge within the size bound of maxArea. The domain is found by nesting
/// level (inside an odd number of rings), so holes stay empty and an island
/// in a hole is meshed. Boundary edges may be split (Steiner points on the
/// rings), never moved, so the mesh covers exactly the polygons.
/// A corner of the input sharper than minAngleDegrees cannot be kept at the
/// bound (traceOutlines cuts convex corners under 60° for that reason).
///
/// @param polygons  rings as produced by traceOutlines: simple, mutually
///                  disjoint, in pixels; orientation is not relied on
/// @param options   see MeshingOptions
/// @return #V×2 vertices in pixels (also the texture coordinates) and #F×3
///         counter-clockwise triangles of the domain only; several polygons
///         give several components. Numbered by spatiallyOrdered (a Hilbert
///         curve), so that neighbours lie near each other in memory.
/// @throws InvalidInput if there is no polygon ("polygons"), a ring has fewer
///         than 3 vertices or a non-finite one ("polygons/p/outer",
///         "polygons/p/holes/h"), or an option is out of range (its name)
/// @throws NumericalFailure if rings cross, nothing is meshed, or refinement
///         exceeds maxVertices
Mesh2 meshPolygons(const std::vector<Polygon>& polygons, const MeshingOptions& options = {});

}  // namespace deform

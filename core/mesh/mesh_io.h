#pragma once
/// Readers and writers for planar meshes in OBJ and OFF text form.

#include <climits>
#include <string>

#include "core/mesh/mesh.h"

namespace deform {

/// Largest mesh a reader builds. A text past them is refused while it is
/// read (TooLarge), so that its size, not the limit, never decides the
/// memory spent: a 171 MB OBJ of 30 million vertices stops at the limit.
struct MeshTextLimits {
  long maxVertices = LONG_MAX;
  /// Triangles after fan triangulation.
  long maxTriangles = LONG_MAX;
};

/// Parses Wavefront OBJ text: `v x y [z]` and `f a b c ...` lines (indices
/// 1-based or negative, `a/t/n` forms accepted, polygons fan-triangulated);
/// other lines are ignored. Vertices given in 3-D must share one z.
/// @throws InvalidInput whose message starts "line N:" on a malformed line, or
///         when z varies between vertices; TooLarge ("vertices" or
///         "triangles") past `limits`
Mesh2 readObj(const std::string& text, const MeshTextLimits& limits = {});

/// Parses OFF text (`OFF`, counts, vertices with 2 or 3 coordinates, faces
/// as `n i0 ... i(n-1)`, fan-triangulated). Comments start with '#'.
/// @throws InvalidInput whose message starts "line N:" on malformed input;
///         TooLarge past `limits` (the counts in the header are checked first)
Mesh2 readOff(const std::string& text, const MeshTextLimits& limits = {});

/// Writes OBJ text with z = 0 and 1-based indices.
std::string writeObj(const Mesh2& mesh);

}  // namespace deform

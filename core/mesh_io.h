#pragma once
/// Readers and writers for planar meshes in OBJ and OFF text form.

#include <string>

#include "core/mesh.h"

namespace deform {

/// Parses Wavefront OBJ text: `v x y [z]` and `f a b c ...` lines (indices
/// 1-based or negative, `a/t/n` forms accepted, polygons fan-triangulated);
/// other lines are ignored. Vertices given in 3-D must share one z.
/// @throws InvalidInput whose message starts "line N:" on a malformed line, or
///         when z varies between vertices
Mesh2 readObj(const std::string& text);

/// Parses OFF text (`OFF`, counts, vertices with 2 or 3 coordinates, faces
/// as `n i0 ... i(n-1)`, fan-triangulated). Comments start with '#'.
/// @throws InvalidInput whose message starts "line N:" on malformed input
Mesh2 readOff(const std::string& text);

/// Writes OBJ text with z = 0 and 1-based indices.
std::string writeObj(const Mesh2& mesh);

}  // namespace deform

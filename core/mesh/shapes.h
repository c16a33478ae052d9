#pragma once
/// Procedural meshes: the benchmark bar and simple samples.

#include "core/mesh/mesh.h"

namespace deform {

/// The benchmark bar: the rectangle [0,4]×[0,1] as a regular grid of `ny`
/// rows and nx = 4(ny−1)+1 columns; vertex j·nx+i sits at
/// (4i/(nx−1), j/(ny−1)); each cell is split along its (i,j)–(i+1,j+1)
/// diagonal; triangles are counter-clockwise.
/// ny = 16, 50, 158, 317 give 976, 9,850, 99,382 and 401,005 vertices.
/// @throws InvalidInput if ny < 2
Mesh2 makeBar(int ny);

/// A grid over [x0,x1]×[y0,y1] with nx×ny vertices, split like makeBar.
/// @throws InvalidInput if nx < 2 or ny < 2 or the box is empty
Mesh2 makeGrid(int nx, int ny, double x0, double y0, double x1, double y1);

}  // namespace deform

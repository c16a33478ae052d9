#include "core/mesh/shapes.h"

#include "core/base/errors.h"

namespace deform {

Mesh2 makeGrid(int nx, int ny, double x0, double y0, double x1, double y1) {
  if (nx < 2 || ny < 2) throw InvalidInput("a grid needs at least 2×2 vertices");
  if (!(x1 > x0) || !(y1 > y0)) throw InvalidInput("a grid needs a non-empty box");
  Mesh2 mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(nx) * ny, 2);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Index v = static_cast<Eigen::Index>(j) * nx + i;
      mesh.vertices(v, 0) = x0 + (x1 - x0) * i / (nx - 1);
      mesh.vertices(v, 1) = y0 + (y1 - y0) * j / (ny - 1);
    }
  mesh.triangles.resize(2 * static_cast<Eigen::Index>(nx - 1) * (ny - 1), 3);
  Eigen::Index t = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
      mesh.triangles.row(t++) << a, b, c;  // split along (i,j)–(i+1,j+1)
      mesh.triangles.row(t++) << a, c, d;
    }
  return mesh;
}

Mesh2 makeBar(int ny) {
  if (ny < 2) throw InvalidInput("the bar needs at least 2 rows");
  return makeGrid(4 * (ny - 1) + 1, ny, 0.0, 0.0, 4.0, 1.0);
}

}  // namespace deform

#include "core/mesh/pins.h"

#include <cmath>
#include <limits>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/locator.h"

namespace deform {

std::vector<int> resolvePins(const Mesh2& mesh, const MeshReport& report,
                             const std::vector<PinSpec>& specs) {
  std::vector<int> pins;
  pins.reserve(specs.size());
  std::vector<int> pinOfVertex(mesh.vertexCount(), -1);
  const PointLocator locator(mesh);
  for (size_t i = 0; i < specs.size(); ++i) {
    const std::string at = std::to_string(i);
    const PinSpec& spec = specs[i];
    if (spec.vertex.has_value() == spec.point.has_value())
      throw InvalidInput("a pin names exactly one of 'vertex' or 'point'", at);
    int v = -1;
    if (spec.vertex) {
      v = *spec.vertex;
      if (v < 0 || v >= mesh.vertexCount())
        throw InvalidInput("vertex " + std::to_string(v) + " is out of range (the mesh has " +
                               std::to_string(mesh.vertexCount()) + " vertices)",
                           at + "/vertex");
      if (report.vertexComponent[v] < 0)
        throw InvalidInput("vertex " + std::to_string(v) + " belongs to no triangle", at + "/vertex");
    } else {
      const Eigen::Vector2d p = *spec.point;
      if (!p.allFinite()) throw InvalidInput("the point is not finite", at + "/point");
      const MeshLocation where = locator.locate(p);
      const int t = where.triangle;
      if (!where.inside)
        throw InvalidInput("the point (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) +
                               ") lies outside the shape",
                           at + "/point");
      // Snap to the nearest vertex of the component that contains the point.
      const int component = report.triangleComponent[t];
      double best = std::numeric_limits<double>::infinity();
      for (int u = 0; u < mesh.vertexCount(); ++u) {
        if (report.vertexComponent[u] != component) continue;
        const double d = (mesh.vertices.row(u).transpose() - p).squaredNorm();
        if (d < best) {
          best = d;
          v = u;
        }
      }
    }
    if (pinOfVertex[v] >= 0)
      throw InvalidInput("pins " + std::to_string(pinOfVertex[v]) + " and " + at +
                             " both hold vertex " + std::to_string(v),
                         at);
    pinOfVertex[v] = static_cast<int>(i);
    pins.push_back(v);
  }
  return pins;
}

}  // namespace deform

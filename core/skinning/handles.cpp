#include "core/skinning/handles.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/locator.h"
#include "core/mesh/pins.h"

namespace deform {
namespace {

double meanEdgeLength(const Mesh2& mesh) {
  double sum = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k)
      sum += (mesh.vertices.row(mesh.triangles(t, k)) - mesh.vertices.row(mesh.triangles(t, (k + 1) % 3))).norm();
  return sum / (3.0 * mesh.triangleCount());
}

double distanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

/// Resolves one pin-like spec as pins are resolved (a vertex, or a point
/// inside the shape snapped to the nearest vertex of its component),
/// reporting errors under `at` (followed by the spec's member when
/// `withMember`: "at/vertex", "at/point").
int resolveOne(const Mesh2& mesh, const MeshReport& report, const PinSpec& spec, const std::string& at,
               bool withMember) {
  try {
    return snapToVertex(mesh, report, spec, "0");
  } catch (const InvalidInput& e) {
    // snapToVertex names "0", "0/vertex" or "0/point": keep the member only.
    const std::string& location = e.location();
    const size_t slash = location.find('/');
    throw InvalidInput(e.what(), slash == std::string::npos || !withMember ? at : at + location.substr(slash));
  }
}

PinSpec pointSpec(const Eigen::Vector2d& p) {
  PinSpec spec;
  spec.point = p;
  return spec;
}

}  // namespace

std::vector<Handle> resolveHandles(const Mesh2& mesh, const MeshReport& report,
                                   const std::vector<HandleSpec>& specs) {
  std::vector<Handle> handles;
  std::vector<int> owner(mesh.vertexCount(), -1);
  const double halfEdge = 0.5 * meanEdgeLength(mesh);
  const PointLocator locator(mesh);
  for (size_t i = 0; i < specs.size(); ++i) {
    const std::string at = std::to_string(i);
    const HandleSpec& spec = specs[i];
    Handle handle;
    handle.type = spec.type;
    if (spec.type == HandleType::Point) {
      PinSpec pin;
      pin.vertex = spec.vertex;
      pin.point = spec.point;
      const int v = resolveOne(mesh, report, pin, at, true);
      handle.vertices = {v};
      handle.restFrom = handle.restTo = mesh.vertices.row(v).transpose();
    } else {
      const Eigen::Vector2d a = spec.from, b = spec.to;
      if (!a.allFinite()) throw InvalidInput("the bone's 'from' end is not finite", at + "/from");
      if (!b.allFinite()) throw InvalidInput("the bone's 'to' end is not finite", at + "/to");
      const int va = resolveOne(mesh, report, pointSpec(a), at + "/from", false);
      const int vb = resolveOne(mesh, report, pointSpec(b), at + "/to", false);
      if ((b - a).norm() <= 1e-9 * std::max(1.0, boundingDiagonal(mesh)) || va == vb)
        throw InvalidInput("the bone has zero length", at);
      // The segment must stay inside the shape: sample it at half-edge spacing.
      const int samples = static_cast<int>(std::ceil((b - a).norm() / halfEdge)) + 1;
      for (int s = 1; s < samples; ++s)
        if (!locator.locate(a + (b - a) * (static_cast<double>(s) / samples)).inside)
          throw InvalidInput("the bone leaves the shape", at);
      handle.vertices = {va, vb};
      for (int v = 0; v < mesh.vertexCount(); ++v)
        if (v != va && v != vb && report.vertexComponent[v] >= 0 &&
            distanceToSegment(mesh.vertices.row(v).transpose(), a, b) <= halfEdge)
          handle.vertices.push_back(v);
      handle.restFrom = a;
      handle.restTo = b;
    }
    for (int v : handle.vertices) {
      if (owner[v] >= 0)
        throw InvalidInput("handles " + std::to_string(owner[v]) + " and " + at + " both hold vertex " +
                               std::to_string(v) + " (coincident handles)",
                           at);
      owner[v] = static_cast<int>(i);
    }
    handles.push_back(std::move(handle));
  }
  return handles;
}

}  // namespace deform

#include "core/mesh/pins.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/locator.h"

namespace deform {
namespace {

/// A barycentric weight this close to 1 puts a point on that corner.
constexpr double kOnVertex = 1e-9;

void checkVertex(const Mesh2& mesh, const MeshReport& report, int v, const std::string& at) {
  if (v < 0 || v >= mesh.vertexCount())
    throw InvalidInput("vertex " + std::to_string(v) + " is out of range (the mesh has " +
                           std::to_string(mesh.vertexCount()) + " vertices)",
                       at + "/vertex");
  if (report.vertexComponent[v] < 0)
    throw InvalidInput("vertex " + std::to_string(v) + " belongs to no triangle", at + "/vertex");
}

/// Where a point lies inside the shape; throws when it is outside.
MeshLocation locateInside(const PointLocator& locator, const Eigen::Vector2d& p,
                          const std::string& at) {
  if (!p.allFinite()) throw InvalidInput("the point is not finite", at + "/point");
  MeshLocation where = locator.locate(p);
  if (!where.inside)
    throw InvalidInput("the point (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) +
                           ") lies outside the shape",
                       at + "/point");
  // Inside up to the locator's tolerance: clamp to the triangle itself.
  where.barycentric = where.barycentric.cwiseMax(0.0);
  where.barycentric /= where.barycentric.sum();
  return where;
}

/// The pin of a point inside the shape.
MeshPin pointPin(const Mesh2& mesh, const MeshLocation& where) {
  Eigen::Index corner = 0;
  if (where.barycentric.maxCoeff(&corner) >= 1 - kOnVertex)
    return MeshPin::atVertex(mesh.triangles(where.triangle, static_cast<int>(corner)));
  return MeshPin::inTriangle(where.triangle, where.barycentric);
}

}  // namespace

void checkPointPin(const Mesh2& mesh, const MeshPin& pin, const std::string& at) {
  if (pin.triangle < 0 || pin.triangle >= mesh.triangleCount())
    throw InvalidInput("pin triangle " + std::to_string(pin.triangle) + " is out of range", at);
  if (!pin.barycentric.allFinite() || pin.barycentric.minCoeff() < 0 ||
      std::abs(pin.barycentric.sum() - 1) > 1e-9)
    throw InvalidInput("a point pin's barycentric weights must be ≥ 0 and sum to 1", at);
}

std::vector<MeshPin> vertexPins(const std::vector<int>& vertices) {
  std::vector<MeshPin> pins;
  pins.reserve(vertices.size());
  for (int v : vertices) pins.push_back(MeshPin::atVertex(v));
  return pins;
}

std::vector<MeshPin> resolvePins(const Mesh2& mesh, const MeshReport& report,
                                 const std::vector<PinSpec>& specs) {
  std::vector<MeshPin> pins;
  pins.reserve(specs.size());
  std::vector<int> pinOfVertex(mesh.vertexCount(), -1);
  const PointLocator locator(mesh);
  const double diagonal = std::max(1e-300, boundingDiagonal(mesh));
  for (size_t i = 0; i < specs.size(); ++i) {
    const std::string at = std::to_string(i);
    const PinSpec& spec = specs[i];
    if (spec.vertex.has_value() == spec.point.has_value())
      throw InvalidInput("a pin names exactly one of 'vertex' or 'point'", at);
    MeshPin pin;
    if (spec.vertex) {
      checkVertex(mesh, report, *spec.vertex, at);
      pin = MeshPin::atVertex(*spec.vertex);
    } else {
      pin = pointPin(mesh, locateInside(locator, *spec.point, at));
    }
    if (pin.isVertex()) {
      const int v = pin.vertex;
      if (pinOfVertex[v] >= 0)
        throw InvalidInput("pins " + std::to_string(pinOfVertex[v]) + " and " + at +
                               " both hold vertex " + std::to_string(v),
                           at);
      pinOfVertex[v] = static_cast<int>(i);
    }
    pins.push_back(pin);
  }
  // Two point pins on one point (to rounding): sorted by position, such
  // pins are neighbours. O(#P log #P).
  std::vector<std::pair<Eigen::Vector2d, int>> points;
  for (size_t i = 0; i < pins.size(); ++i)
    if (!pins[i].isVertex()) points.push_back({pins[i].rest(mesh), static_cast<int>(i)});
  std::sort(points.begin(), points.end(), [](const auto& a, const auto& b) {
    return a.first.x() < b.first.x() || (a.first.x() == b.first.x() && a.first.y() < b.first.y());
  });
  for (size_t k = 1; k < points.size(); ++k)
    if ((points[k].first - points[k - 1].first).norm() <= 1e-12 * diagonal) {
      const int first = std::min(points[k].second, points[k - 1].second);
      const int second = std::max(points[k].second, points[k - 1].second);
      throw InvalidInput("pins " + std::to_string(first) + " and " + std::to_string(second) +
                             " hold the same point",
                         std::to_string(second));
    }
  return pins;
}

int snapToVertex(const Mesh2& mesh, const MeshReport& report, const PinSpec& spec,
                 const std::string& at) {
  if (spec.vertex.has_value() == spec.point.has_value())
    throw InvalidInput("a pin names exactly one of 'vertex' or 'point'", at);
  if (spec.vertex) {
    checkVertex(mesh, report, *spec.vertex, at);
    return *spec.vertex;
  }
  const PointLocator locator(mesh);
  const Eigen::Vector2d p = *spec.point;
  const MeshLocation where = locateInside(locator, p, at);
  // The nearest vertex of the component that contains the point.
  const int component = report.triangleComponent[where.triangle];
  double best = std::numeric_limits<double>::infinity();
  int v = -1;
  for (int u = 0; u < mesh.vertexCount(); ++u) {
    if (report.vertexComponent[u] != component) continue;
    const double d = (mesh.vertices.row(u).transpose() - p).squaredNorm();
    if (d < best) {
      best = d;
      v = u;
    }
  }
  return v;
}

}  // namespace deform

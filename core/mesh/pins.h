#pragma once
/// Pins: what a user holds on a shape, given as a vertex or as a point of it.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

/// One pin as a client names it: exactly one of `vertex` or `point` is set.
struct PinSpec {
  std::optional<int> vertex;
  std::optional<Eigen::Vector2d> point;
};

/// A pin resolved on a mesh: a vertex, or a point inside a triangle held by
/// its barycentric combination of the triangle's corners (so the point
/// itself, not a vertex near it, reaches the target).
struct MeshPin {
  int vertex = -1;    // ≥ 0 for a vertex pin
  int triangle = -1;  // ≥ 0 for a point pin
  /// A point pin's weights on the triangle's corners: ≥ 0, summing to 1,
  /// none of them 1 (a point on a vertex is a vertex pin).
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();

  static MeshPin atVertex(int v) {
    MeshPin pin;
    pin.vertex = v;
    return pin;
  }
  static MeshPin inTriangle(int t, const Eigen::Vector3d& weights) {
    MeshPin pin;
    pin.triangle = t;
    pin.barycentric = weights;
    return pin;
  }
  bool isVertex() const { return vertex >= 0; }
  /// The pin's position in pose X (#V×2): its vertex's row, or the weighted
  /// corners of its triangle on `mesh`.
  Eigen::Vector2d at(const Mesh2& mesh, const Eigen::MatrixX2d& X) const {
    if (isVertex()) return X.row(vertex).transpose();
    Eigen::Vector2d p = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) p += barycentric[k] * X.row(mesh.triangles(triangle, k)).transpose();
    return p;
  }
  /// The pin's rest position.
  Eigen::Vector2d rest(const Mesh2& mesh) const { return at(mesh, mesh.vertices); }
  /// The pin's mesh component.
  int component(const Mesh2& mesh, const MeshReport& report) const {
    return isVertex() ? report.vertexComponent[vertex]
                      : report.vertexComponent[mesh.triangles(triangle, 0)];
  }
  bool operator==(const MeshPin& o) const {
    return vertex == o.vertex && triangle == o.triangle && barycentric == o.barycentric;
  }
  bool operator!=(const MeshPin& o) const { return !(*this == o); }
};

/// Checks that a point pin names a triangle of `mesh` and weights of a point
/// in it (≥ 0, summing to 1), as resolvePins makes them.
/// @throws InvalidInput at `at`
void checkPointPin(const Mesh2& mesh, const MeshPin& pin, const std::string& at);

/// Vertex pins for distinct vertex indices.
std::vector<MeshPin> vertexPins(const std::vector<int>& vertices);

/// Resolves pins on a mesh.
///
/// A vertex must belong to a triangle. A point must lie inside the shape (in
/// some triangle) and is held where it is: a point pin of the triangle that
/// holds it, or a vertex pin when it lies on a vertex (within 1e-9 of the
/// triangle's size in barycentric terms).
/// @param mesh    validated mesh
/// @param report  its validation report (components)
/// @param specs   #P pins
/// @return #P pins, in the order given
/// @throws InvalidInput with location "i/vertex" (out of range or unreferenced),
///         "i/point" (outside the shape, not finite) or "i" (two pins on one
///         vertex or one point)
std::vector<MeshPin> resolvePins(const Mesh2& mesh, const MeshReport& report,
                                 const std::vector<PinSpec>& specs);

/// The vertex a handle-like spec names: its vertex, or for a point inside the
/// shape the nearest vertex of the component that holds it (skinning handles
/// sit on vertices).
/// @throws InvalidInput at `at` + "/vertex" or "/point", as resolvePins
int snapToVertex(const Mesh2& mesh, const MeshReport& report, const PinSpec& spec,
                 const std::string& at);

}  // namespace deform

#pragma once
/// Planar triangle meshes and their validation.

#include <Eigen/Core>
#include <vector>

namespace deform {

/// A planar triangle mesh.
struct Mesh2 {
  /// #V×2 vertex positions.
  Eigen::MatrixX2d vertices;
  /// #F×3 vertex indices into `vertices`, counter-clockwise after validation.
  Eigen::MatrixX3i triangles;

  int vertexCount() const { return static_cast<int>(vertices.rows()); }
  int triangleCount() const { return static_cast<int>(triangles.rows()); }
};

/// What validation found (and fixed) in a mesh.
struct MeshReport {
  /// Number of connected components (triangles joined through shared vertices,
  /// which is what couples them in a deformation).
  int componentCount = 0;
  /// #V component index per vertex, in [0, componentCount); -1 for a vertex
  /// that no triangle references.
  Eigen::VectorXi vertexComponent;
  /// #F component index per triangle.
  Eigen::VectorXi triangleComponent;
  /// Vertices referenced by no triangle (ascending). They are kept, and
  /// never move under deformation.
  std::vector<int> unreferencedVertices;
  /// Components whose triangles were all clockwise and have been flipped.
  std::vector<int> flippedComponents;
  /// Number of boundary edges (edges used by exactly one triangle).
  int boundaryEdgeCount = 0;
};

/// Limits on what validation accepts.
struct MeshLimits {
  /// A triangle whose area is below `relativeAreaTolerance` times the square
  /// of its longest edge is degenerate.
  double relativeAreaTolerance = 1e-12;
};

/// Validates a mesh in place; runs in release builds.
///
/// Checks: at least one triangle; indices in range; finite coordinates; no
/// triangle with a repeated vertex, (relatively) zero area or an area that
/// overflows a double; no triangle repeated (same three vertices in any
/// order); every edge used by at most two triangles (edge-manifold);
/// orientation consistent across every shared edge, and the same sign of
/// signed area throughout each component (no fold-overs).
/// A component that is consistently clockwise is flipped to counter-clockwise
/// (reported in `flippedComponents`), not rejected.
///
/// @param mesh  mesh to validate; triangles of clockwise components are reordered
/// @return components, unreferenced vertices and what was flipped
/// @throws InvalidInput naming the offending element ("vertices/i", "triangles/t")
MeshReport validateMesh(Mesh2& mesh, const MeshLimits& limits = {});

/// The triangles around each vertex, in compressed rows: those of vertex v are
/// triangles[start[v]] … triangles[start[v + 1] − 1], in ascending order.
/// O(#V + #F); indices must be in range.
struct VertexTriangles {
  explicit VertexTriangles(const Mesh2& mesh);
  std::vector<int> start;  // #V + 1
  std::vector<int> triangles;
};

/// Signed area of triangle t (positive when counter-clockwise).
double signedArea(const Mesh2& mesh, int t);

/// Length of the bounding-box diagonal of the referenced vertices.
double boundingDiagonal(const Mesh2& mesh);

}  // namespace deform

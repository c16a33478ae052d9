#pragma once
/// As-rigid-as-possible shape interpolation between two poses
/// [Alexa, Cohen-Or & Levin 2000].
///
/// Pose A (`from`) and pose B (`to`) are two #V×2 vertex arrays of one
/// triangulation. Per triangle t the affine map A→B has the 2×2 linear part
/// J_t, decomposed as J_t = R(θ_t) S_t with R(θ) the rotation by θ and S_t
/// symmetric (in 2-D, R is the rotation of J's conformal part, so S = RᵀJ is
/// symmetric; it is positive definite unless the triangle is inverted in B).
/// The in-between linear part at time t is
///
///   J_t(t) = R(t θ_t) · ((1 − t) I + t S_t),
///
/// i.e. the rotation is interpolated as an angle and the stretch linearly.
/// The vertices of frame t minimise
///
///   E(X) = Σ_t area_t(A) ‖∇_A X|_t − J_t(t)‖²_F
///
/// where ∇_A X|_t is the linear part of the affine map taking triangle t in
/// pose A onto the unknowns X: one solve with the cotangent Laplacian of pose A,
/// factored once in the constructor, for both coordinates at once. E fixes X
/// up to one translation per connected component; that translation is chosen
/// so that the component's centroid (or an anchor vertex) moves on the straight
/// line from A to B. E(A) = 0 at t = 0 and E(B) = 0 at t = 1, so the frames pass
/// through both poses. The problem being linear, each frame is solved for its
/// offset from the nearer key pose (A below t = ½, B from ½ on), which keeps
/// rounding errors proportional to the distance from that pose: A and B come
/// out to rounding with no special case (solves from A and from B agree to
/// about 1e-12 of the shape's size on a 9,850-vertex bar).
///
/// Angles. θ_t is made consistent across the mesh by propagation over
/// edge-adjacent triangles (continued through shared vertices where a
/// component is joined only at a vertex): each triangle takes the θ + 2πk
/// nearest that of the neighbour it is reached from, so that neighbours never
/// turn opposite ways round and total turns beyond 180° (a strip curled by
/// 270°) interpolate. The propagation grows a minimum spanning tree of the
/// wrapped angle differences (quality-guided, as in phase unwrapping) rather
/// than a plain breadth-first tree; the two agree wherever consistent angles
/// exist, and where the rotations of B wind around a vertex (a pinched spot)
/// the unavoidable 2π cut falls on the roughest edges. Per connected
/// component, all angles are then shifted by one multiple of 2π so that the
/// component's area-weighted mean angle lies in (−π, π]: a shape turned
/// rigidly by 270° is interpolated as a turn by −90° (the short way), while a
/// strip whose two ends differ by 270° bends through it.
///
/// Angles are in radians, positive from +x towards +y (counter-clockwise with
/// y up, clockwise on screen with y down).

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform {

/// How the translation of each connected component is fixed in a frame.
struct ArapInterpolationOptions {
  enum class Anchor {
    /// The component's area centroid: Σ_i m_i x_i / Σ_i m_i with m_i the lumped
    /// (barycentric) vertex areas of pose A — the exact area centroid of the
    /// component in pose A, and its rigid image in B when B is a rigid motion
    /// of A — moves linearly from its value in A to its value in B.
    Centroid,
    /// Vertex `anchorVertex` moves linearly from A to B, carrying its
    /// component; the other components use their centroids.
    Vertex,
  };
  Anchor anchor = Anchor::Centroid;
  /// With Anchor::Vertex: a vertex referenced by some triangle.
  int anchorVertex = 0;
};

class SpdSolver;

/// Precomputation for one triangulation and one pair of poses; immutable, so
/// `frame` may be called from several threads at once.
class ArapInterpolator {
 public:
  /// Validates the inputs, decomposes the per-triangle maps, makes the angles
  /// consistent and factors the Laplacian of pose A.
  /// O(factorization), like ArapDeformer's constructor.
  /// @param mesh     the triangulation: its triangles are used, and it is
  ///                 validated (again) with its own vertices (e.g. the rest
  ///                 pose), which are not otherwise used
  /// @param from     #V×2 pose A (need not be mesh.vertices; triangles may be
  ///                 inverted in it but not degenerate)
  /// @param to       #V×2 pose B (anything finite; inverted triangles allowed)
  /// @param options  how each component's translation is fixed
  /// @throws InvalidInput on an invalid mesh (validateMesh's locations:
  ///         "triangles/t", "vertices/i", ...); "from" / "to" when a pose does
  ///         not have #V rows; "from/i" / "to/i" when row i is not finite;
  ///         "triangles/t" when triangle t is degenerate in pose A (area at most
  ///         1e-12 times its longest edge squared, like validateMesh);
  ///         "anchorVertex" when the anchor is out of range or unreferenced
  /// @throws NumericalFailure if the factorization fails
  ArapInterpolator(Mesh2 mesh, Eigen::MatrixX2d from, Eigen::MatrixX2d to,
                   ArapInterpolationOptions options = {});
  ~ArapInterpolator();
  ArapInterpolator(const ArapInterpolator&) = delete;
  ArapInterpolator& operator=(const ArapInterpolator&) = delete;

  /// The in-between pose at time t. O(#F) to build the right-hand side, then
  /// one solve with the prefactored matrix.
  /// @param t  0 gives A, 1 gives B (to rounding); values outside [0, 1]
  ///           extrapolate (rotations keep turning, stretches keep growing)
  /// @return #V×2 positions; vertices referenced by no triangle are blended
  ///         linearly, (1 − t) A + t B
  /// @throws InvalidInput ("t") if t is not finite
  Eigen::MatrixX2d frame(double t) const;

  /// The triangulation (validated; clockwise components flipped).
  const Mesh2& mesh() const { return mesh_; }
  const Eigen::MatrixX2d& from() const { return from_; }
  const Eigen::MatrixX2d& to() const { return to_; }
  const ArapInterpolationOptions& options() const { return options_; }
  /// #F consistent rotation angles θ_t of the A→B maps, radians (see above).
  const Eigen::VectorXd& angles() const { return angles_; }
  /// Number of connected components (triangles joined through shared vertices).
  int componentCount() const { return componentCount_; }

 private:
  struct Impl;
  Mesh2 mesh_;
  Eigen::MatrixX2d from_, to_;
  ArapInterpolationOptions options_;
  Eigen::VectorXd angles_;
  int componentCount_ = 0;
  std::unique_ptr<const Impl> impl_;
};

/// Linear vertex blend, the naive comparison: (1 − t) from + t to. It shortens
/// rotated parts (a link turned by φ comes out |cos(φ/2)| of its length at t = ½).
/// @param from  #V×2 pose A
/// @param to    #V×2 pose B
/// @param t     any finite value (outside [0, 1] extrapolates)
/// @throws InvalidInput ("to" when the sizes differ; "from/i", "to/i" when row
///         i is not finite; "t" when t is not finite)
Eigen::MatrixX2d linearBlend(const Eigen::MatrixX2d& from, const Eigen::MatrixX2d& to, double t);

}  // namespace deform

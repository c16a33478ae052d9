#pragma once
/// Moving-least-squares deformation [Schaefer, McPhail & Warren 2006,
/// "Image Deformation Using Moving Least Squares"], of scattered points and
/// (mesh-free) of images.
///
/// For each point v independently, with control points p_j dragged to q_j,
/// weights w_j = 1/|p_j − v|^(2α), weighted centroids p* = Σ w_j p_j / Σ w_j
/// and q* likewise, p̂_j = p_j − p*, q̂_j = q_j − q*, f(v) = l_v(v − p*) + q*
/// where the linear map l_v minimises
///
///   Σ_j w_j |l_v(p̂_j) − q̂_j|²
///
/// over all linear maps (Affine), rotations times a uniform scale
/// (Similarity) or rotations (Rigid). In closed form, writing d = v − p*, a 2-vector
/// (x, y) also as the complex number x + iy, and conj for the conjugate:
///
///   Affine:      f(v) = Σ_j A_j q̂_j + q*,   A_j = w_j dᵀ (Σ_i w_i p̂_i p̂_iᵀ)⁻¹ p̂_j  (scalars)
///   Similarity:  f(v) = Σ_j A_j q̂_j + q*,   A_j = w_j conj(p̂_j) d / μ_s,  μ_s = Σ_i w_i |p̂_i|²
///   Rigid:       f(v) = |d| f⃗/|f⃗| + q*,     f⃗ = Σ_j A_j q̂_j with the similarity A_j
///
/// (the paper's 2×2 A_j of the similarity case is multiplication by the
/// complex number A_j). Only the A_j and w_j depend on the rest points and v,
/// so MlsDeformer computes them once and a drag costs O(#H) per point.
///
/// Special cases, all continuous limits of the formulas:
/// - a point that coincides with a rest control point maps exactly to that
///   point's target;
/// - where the per-point fit is degenerate — all the weight on one control
///   point (weights that underflow, e.g. for a very large α) — the point is
///   carried by the weighted translation, f(v) = d + q*;
/// - Rigid, where f⃗ = 0 (e.g. all targets on one point): no rotation, f(v) = d + q*.
///
/// Coordinates are in any consistent unit (pixels, y down, for images); the
/// maps are equivariant under translation of the rest or target points.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "core/base/image_rgba8.h"
#include "core/methods/pin_deformer.h"

namespace deform {

enum class MlsVariant { Affine, Similarity, Rigid };

struct MlsOptions {
  /// Class of the locally fitted transformation. Rigid bends without
  /// shearing or scaling (the paper's choice for images); Similarity may also
  /// scale; Affine may shear.
  MlsVariant variant = MlsVariant::Rigid;
  /// Weight falloff α in w_j = 1/|p_j − v|^(2α), finite and > 0. Larger
  /// values make the map follow the nearest control points more closely.
  double alpha = 1.0;
};

/// Fewest control points a variant needs: Affine 3 (not collinear),
/// Similarity and Rigid 2.
int minimumHandles(MlsVariant variant);

/// MLS precomputation for fixed rest control points and fixed evaluation
/// points. Immutable; `solve` may be called from several threads at once.
/// Memory: 2 (Affine) or 3 (Similarity, Rigid) doubles per point per control
/// point, plus two doubles and an int per point.
class MlsDeformer final : public PinDeformer {
 public:
  /// Computes the weights and A_j of every point. O(#V·#H), parallel over points.
  /// @param restHandles  #H×2 rest positions p_j of the control points:
  ///                     finite, distinct, at least minimumHandles(variant)
  ///                     of them, not collinear for Affine
  /// @param points       #V×2 points v to deform (finite)
  /// @param options      variant and α
  /// @throws InvalidInput ("rest": too few control points, or collinear for
  ///         Affine — within 1e-9 of their extent; "rest/i": not finite, or
  ///         equal to an earlier one; "points/i": not finite; "alpha": not
  ///         finite or ≤ 0)
  MlsDeformer(Eigen::MatrixX2d restHandles, Eigen::MatrixX2d points, MlsOptions options = {});

  /// The deformed points f(v). O(#V·#H), parallel over points.
  /// @param targets  #H×2 positions q_j of the control points, in rest order
  ///                 (finite; may coincide)
  /// @return #V×2 deformed points, in point order
  /// @throws InvalidInput ("targets": not #H rows; "targets/i": not finite)
  Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const override;

  int handleCount() const { return static_cast<int>(rest_.rows()); }
  int pointCount() const { return static_cast<int>(points_.rows()); }
  const Eigen::MatrixX2d& restHandles() const { return rest_; }
  const Eigen::MatrixX2d& points() const { return points_; }
  const MlsOptions& options() const { return options_; }

 private:
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::MatrixX2d rest_;
  Eigen::MatrixX2d points_;
  MlsOptions options_;
  RowMatrix weights_;         // #V×#H normalised weights w_j / Σ w_i (for q*)
  RowMatrix coeffRe_;         // #V×#H A_j (Affine) or Re A_j (Similarity, Rigid)
  RowMatrix coeffIm_;         // #V×#H Im A_j (Similarity, Rigid); empty for Affine
  Eigen::MatrixX2d offsets_;  // #V×2 d = v − p*
  std::vector<int> kind_;     // per point: control point index it sits on, or a fit kind (< 0)
};

/// One-off MLS deformation, without storing the O(#V·#H) precomputation
/// (the same arithmetic as MlsDeformer, so the results agree exactly).
/// @param rest     #H×2 rest control points (as for MlsDeformer)
/// @param targets  #H×2 dragged control points
/// @param points   #V×2 points to deform
/// @return #V×2 deformed points
/// @throws InvalidInput as MlsDeformer's constructor and solve
Eigen::MatrixX2d mlsDeform(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& targets,
                           const Eigen::MatrixX2d& points, const MlsOptions& options = {});

struct MlsWarpOptions {
  MlsOptions mls;
  /// Side of the cells at whose corners the map is evaluated exactly (pixels,
  /// ≥ 1); inside a cell it is interpolated bilinearly. 1 evaluates MLS at
  /// every pixel.
  int cellSize = 8;
  /// Colour of output pixels whose source lies outside the input image,
  /// straight-alpha RGBA.
  std::array<std::uint8_t, 4> background = {0, 0, 0, 0};
};

/// Warps an image so that the picture at the rest control points moves to
/// the targets, mesh-free (a "puppet" or "liquify with rigidity" tool).
///
/// Backward mapping: each output pixel centre c = (x + ½, y + ½) (pixels,
/// y down) reads the input at m(c), where m is the MLS map with the roles
/// swapped — control points at the targets, dragged to the rest positions.
/// m is evaluated at the centres of the pixels at multiples of cellSize in x
/// and y (and of the last row and column), and interpolated bilinearly
/// between them. The input is sampled bilinearly in premultiplied alpha, so
/// that transparent texels lend no colour, clamped at the border (texel
/// centres at half-integers); sources outside [0, width]×[0, height] give the
/// background. A source within 1e-6 px of a texel centre reads that texel's
/// bytes unchanged, so an identity (targets == rest) or a whole-pixel
/// translation, rotation by quarter turns etc. reproduces pixels exactly.
/// Rows are computed in parallel (OpenMP). Since the backward map's control
/// points are the targets, every drag is a new fit: there is no
/// precomputation to reuse. Cost O(#H·(width·height/cellSize²) + width·height).
///
/// @param image    input, straight alpha
/// @param rest     #H×2 control points on the input (pixels), valid for
///                 options.mls.variant as for MlsDeformer
/// @param targets  #H×2 where they are dragged to (pixels); also a valid
///                 control point set, since the backward map is fitted there
/// @return image of the input's size, straight alpha
/// @throws InvalidInput ("image": empty, or pixels.size() != 4·width·height;
///         "cellSize": < 1; "alpha": not finite or ≤ 0; "rest", "rest/i":
///         as for MlsDeformer; "targets": not #H rows, or collinear for
///         Affine; "targets/i": not finite, or on an earlier target)
ImageRgba8 warpImage(const ImageRgba8& image, const Eigen::MatrixX2d& rest,
                     const Eigen::MatrixX2d& targets, const MlsWarpOptions& options = {});

}  // namespace deform

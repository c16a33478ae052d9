#pragma once
/// Interpolating warps through dragged pins: the baselines that
/// shape-preserving deformation is measured against. Neither has a notion of
/// rigidity: a uniform stretch or shear costs them nothing, so a far drag
/// shears the shape instead of bending it.
///
/// Both take the pins' rest positions and the points to move (mesh vertices,
/// pixel centres, ...) once, precompute everything that depends on them, and
/// then map each new set of pin targets with one small fit and one product.
/// Objects are immutable; `solve` may be called from several threads.

#include <Eigen/Core>
#include <Eigen/LU>

#include "core/methods/pin_deformer.h"

namespace deform {

/// Least-squares affine warp through the pins: the 2×3 map A = [M | t]
/// minimising Σ_i ‖M p_i + t − q_i‖², applied to every point.
/// Needs at least three pins that are not collinear (else the fit is not
/// unique). There is deliberately no fallback to a translation or a
/// similarity for fewer pins: callers who want those should ask for them.
class AffineInterpolant final : public PinDeformer {
 public:
  /// O(#P + #V).
  /// @param rest    #P×2 rest positions of the pins
  /// @param points  #V×2 points to deform
  /// @throws InvalidInput ("rest": fewer than 3 pins, or all collinear;
  ///         "rest/i", "points/i": not finite)
  AffineInterpolant(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& points);

  /// The affine map fitted to `targets`, applied to the points. O(#P + #V).
  /// @param targets  #P×2 dragged pin positions, in the order of `rest`
  /// @return #V×2 deformed points
  /// @throws InvalidInput ("targets": wrong row count; "targets/i": not finite)
  Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const override;

  /// The fitted map [M | t] for `targets` (x ↦ M x + t). Same errors as `solve`.
  Eigen::Matrix<double, 2, 3> transform(const Eigen::MatrixX2d& targets) const;

  /// One-off fit without precomputation. Same errors as the constructor and
  /// `solve` ("rest", "rest/i", "targets", "targets/i").
  /// @param rest     #P×2 rest positions, P ≥ 3, not all collinear
  /// @param targets  #P×2 target positions
  static Eigen::Matrix<double, 2, 3> fit(const Eigen::MatrixX2d& rest,
                                         const Eigen::MatrixX2d& targets);

  int pinCount() const { return static_cast<int>(solve_.cols()); }
  int pointCount() const { return static_cast<int>(points_.rows()); }

 private:
  // Pins normalised to zero mean and unit RMS radius for conditioning:
  // p̃ = (p − mean) / scale. In those coordinates the fit is X = solve_ · Q
  // (3×2, rows: x̃, ỹ, 1 coefficients) and the result points_ · X.
  Eigen::Vector2d mean_;
  double scale_ = 1;
  Eigen::Matrix<double, 3, Eigen::Dynamic> solve_;   // 3×#P pseudo-inverse of [p̃ 1]
  Eigen::Matrix<double, Eigen::Dynamic, 3> points_;  // #V×3 [x̃ ỹ 1]
};

/// Thin-plate spline through the pins [Duchon 1976; Bookstein 1989]:
///
///   f(x) = a + M x + Σ_i w_i φ(‖x − p_i‖),  φ(r) = r² log r,
///
/// the map of least bending energy ∫ ‖∇²f‖² with f(p_i) = q_i. Coefficients
/// solve, for both coordinates at once,
///
///   [K + λ I   Π] [w]   [Q]
///   [Πᵀ        0] [c] = [0],   K_ij = φ(‖p_i − p_j‖),  Π = [1 x y],
///
/// factored once per rest pin set (dense pivoted LU of (#P+3)², which is
/// small). λ = 0 interpolates exactly; λ > 0 trades closeness for smoothness
/// (the smoothing spline). Coordinates are normalised (pins centred, unit RMS
/// radius) before φ is applied, so λ does not depend on the pixel scale; with
/// λ = 0 the normalisation does not change the map. An affine map of the pins
/// is reproduced exactly (w = 0).
class ThinPlateSpline final : public PinDeformer {
 public:
  /// O(#P³ + #V·#P); keeps a #V×(#P+3) kernel matrix (8·#V·(#P+3) bytes).
  /// @param rest            #P×2 rest positions of the pins, P ≥ 3, not all collinear
  /// @param points          #V×2 points to deform
  /// @param regularization  λ ≥ 0, added to K's diagonal (normalised units)
  /// @throws InvalidInput ("rest": fewer than 3 pins or all collinear;
  ///         "rest/i": not finite, or coincident with an earlier pin;
  ///         "points/i": not finite; "regularization": negative or not finite)
  /// @throws NumericalFailure if the system is numerically singular
  ThinPlateSpline(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& points,
                  double regularization = 0);

  /// One (#P+3)² solve and one #V×(#P+3) by (#P+3)×2 product, on all cores.
  /// @param targets  #P×2 dragged pin positions, in the order of `rest`
  /// @return #V×2 deformed points
  /// @throws InvalidInput ("targets": wrong row count; "targets/i": not finite)
  Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const override;

  /// (#P+3)×2 coefficients for `targets`: rows 0..P−1 are the w_i, then the
  /// constant, x and y rows of the affine part, all in normalised coordinates
  /// (x̃ = (x − mean) / scale). Same errors as `solve`.
  Eigen::MatrixX2d coefficients(const Eigen::MatrixX2d& targets) const;

  int pinCount() const { return static_cast<int>(pins_.rows()); }
  int pointCount() const { return static_cast<int>(kernel_.rows()); }
  double regularization() const { return regularization_; }

 private:
  Eigen::MatrixX2d pins_;  // normalised
  Eigen::Vector2d mean_;
  double scale_ = 1;
  double regularization_ = 0;
  double systemScale_ = 1;                   // √(1 + λ), the diagonal scaling of the system
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;  // of the scaled (#P+3)² system
  Eigen::MatrixXd kernel_;  // #V×(#P+3): [φ(‖x̃ − p̃_i‖)…, 1, x̃, ỹ]
};

}  // namespace deform

#include "core/methods/baselines.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>

#include "core/base/errors.h"

namespace deform {
namespace {

/// Pins whose second moment about their mean, relative to its trace, has an
/// eigenvalue below this are collinear: the affine fit is not unique.
constexpr double kCollinear = 1e-12;
/// Thin-plate pins closer than this (in RMS radii) coincide.
constexpr double kCoincident = 1e-12;
/// A thin-plate system whose estimated reciprocal condition number is below
/// this is treated as singular.
constexpr double kSingular = 1e-14;
/// Rows per parallel block of the dense products.
constexpr Eigen::Index kRowBlock = 2048;

void checkFinite(const Eigen::MatrixX2d& m, const std::string& name) {
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    if (!m.row(i).allFinite())
      throw InvalidInput("position is not finite", name + "/" + std::to_string(i));
}

void checkTargets(const Eigen::MatrixX2d& targets, Eigen::Index pinCount) {
  if (targets.rows() != pinCount)
    throw InvalidInput("expected " + std::to_string(pinCount) + " targets (one per pin), got " +
                           std::to_string(targets.rows()),
                       "targets");
  checkFinite(targets, "targets");
}

/// Centre and scale of pins normalised to zero mean and unit RMS radius.
struct Normalisation {
  Eigen::Vector2d mean;
  double scale;
};

/// Checks that there are ≥ 3 finite pins, not all collinear, and returns
/// their normalisation.
Normalisation checkPins(const Eigen::MatrixX2d& rest) {
  checkFinite(rest, "rest");
  if (rest.rows() < 3)
    throw InvalidInput("at least 3 pins are needed, got " + std::to_string(rest.rows()), "rest");
  Normalisation n;
  n.mean = rest.colwise().mean().transpose();
  const Eigen::MatrixX2d centred = rest.rowwise() - n.mean.transpose();
  const Eigen::Matrix2d moment = centred.transpose() * centred / static_cast<double>(rest.rows());
  n.scale = std::sqrt(moment.trace());
  const Eigen::Vector2d eigen =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(moment, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(n.scale > 0) || !(eigen.minCoeff() > kCollinear * moment.trace()))
    throw InvalidInput("the pins are collinear, so no unique affine map fits them", "rest");
  return n;
}

/// out = A · B, in parallel blocks of rows (Eigen's own product does not
/// split a two-column result well).
Eigen::MatrixX2d product(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  Eigen::MatrixX2d out(A.rows(), 2);
  const Eigen::Index blocks = (A.rows() + kRowBlock - 1) / kRowBlock;
#pragma omp parallel for schedule(static) if (blocks > 1)
  for (Eigen::Index b = 0; b < blocks; ++b) {
    const Eigen::Index start = b * kRowBlock, rows = std::min(kRowBlock, A.rows() - start);
    out.middleRows(start, rows).noalias() = A.middleRows(start, rows) * B;
  }
  return out;
}

/// φ(r) = r² log r from d = r², with φ(0) = 0.
inline double thinPlate(double d) { return d > 0 ? 0.5 * d * std::log(d) : 0.0; }

}  // namespace

AffineInterpolant::AffineInterpolant(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& points) {
  const Normalisation n = checkPins(rest);
  checkFinite(points, "points");
  mean_ = n.mean;
  scale_ = n.scale;
  const Eigen::Index np = rest.rows();
  Eigen::Matrix<double, Eigen::Dynamic, 3> Q(np, 3);
  Q.leftCols<2>() = (rest.rowwise() - mean_.transpose()) / scale_;
  Q.col(2).setOnes();
  // Pseudo-inverse (QᵀQ)⁻¹Qᵀ; QᵀQ is well conditioned after normalisation
  // (block diagonal, eigenvalues bounded below by the collinearity check).
  const Eigen::Matrix3d normal = Q.transpose() * Q;
  solve_ = normal.ldlt().solve(Q.transpose());
  points_.resize(points.rows(), 3);
  points_.leftCols<2>() = (points.rowwise() - mean_.transpose()) / scale_;
  points_.col(2).setOnes();
}

Eigen::MatrixX2d AffineInterpolant::solve(const Eigen::MatrixX2d& targets) const {
  checkTargets(targets, solve_.cols());
  const Eigen::Matrix<double, 3, 2> X = solve_ * targets;  // O(#P)
  return points_ * X;                                      // O(#V)
}

Eigen::Matrix<double, 2, 3> AffineInterpolant::transform(const Eigen::MatrixX2d& targets) const {
  checkTargets(targets, solve_.cols());
  const Eigen::Matrix<double, 3, 2> X = solve_ * targets;
  // q = Xᵀ [(x − mean) / scale; 1] = M x + t.
  Eigen::Matrix<double, 2, 3> A;
  A.leftCols<2>() = X.topRows<2>().transpose() / scale_;
  A.col(2) = X.row(2).transpose() - A.leftCols<2>() * mean_;
  return A;
}

Eigen::Matrix<double, 2, 3> AffineInterpolant::fit(const Eigen::MatrixX2d& rest,
                                                   const Eigen::MatrixX2d& targets) {
  return AffineInterpolant(rest, Eigen::MatrixX2d(0, 2)).transform(targets);
}

ThinPlateSpline::ThinPlateSpline(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& points,
                                 double regularization)
    : regularization_(regularization) {
  const Normalisation n = checkPins(rest);
  checkFinite(points, "points");
  if (!(regularization >= 0) || !std::isfinite(regularization))
    throw InvalidInput("the regularization must be finite and ≥ 0", "regularization");
  mean_ = n.mean;
  scale_ = n.scale;
  pins_ = (rest.rowwise() - mean_.transpose()) / scale_;
  const Eigen::Index np = pins_.rows(), size = np + 3;

  // Coincident pins make K's rows equal: the interpolation is contradictory
  // or redundant. O(#P²), small next to the factorization.
  for (Eigen::Index j = 1; j < np; ++j)
    for (Eigen::Index i = 0; i < j; ++i)
      if ((pins_.row(i) - pins_.row(j)).squaredNorm() <= kCoincident * kCoincident)
        throw InvalidInput("pin coincides with pin " + std::to_string(i),
                           "rest/" + std::to_string(j));

  // Solved as D A D y = D b, x = D y with D = diag(I/√s, √s I), s = 1 + λ:
  // a large λ would otherwise dwarf the affine block (condition ~ λ²).
  systemScale_ = std::sqrt(1 + regularization);
  const double s = 1 + regularization;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(size, size);
  for (Eigen::Index j = 0; j < np; ++j) {
    for (Eigen::Index i = 0; i < j; ++i)
      A(i, j) = A(j, i) = thinPlate((pins_.row(i) - pins_.row(j)).squaredNorm()) / s;
    A(j, j) = regularization / s;
    A(j, np) = A(np, j) = 1;
    A(j, np + 1) = A(np + 1, j) = pins_(j, 0);
    A(j, np + 2) = A(np + 2, j) = pins_(j, 1);
  }
  lu_.compute(A);
  if (!(lu_.rcond() > kSingular))
    throw NumericalFailure("the thin-plate spline system is numerically singular");

  // Kernel between the points and the pins, and the affine columns.
  const Eigen::Index nv = points.rows();
  kernel_.resize(nv, size);
#pragma omp parallel for schedule(static) if (nv * np > (1 << 16))
  for (Eigen::Index v = 0; v < nv; ++v) {
    const double x = (points(v, 0) - mean_.x()) / scale_, y = (points(v, 1) - mean_.y()) / scale_;
    for (Eigen::Index i = 0; i < np; ++i) {
      const double dx = x - pins_(i, 0), dy = y - pins_(i, 1);
      kernel_(v, i) = thinPlate(dx * dx + dy * dy);
    }
    kernel_(v, np) = 1;
    kernel_(v, np + 1) = x;
    kernel_(v, np + 2) = y;
  }
}

Eigen::MatrixX2d ThinPlateSpline::coefficients(const Eigen::MatrixX2d& targets) const {
  checkTargets(targets, pins_.rows());
  const Eigen::Index np = pins_.rows();
  Eigen::MatrixX2d rhs = Eigen::MatrixX2d::Zero(np + 3, 2);
  rhs.topRows(np) = targets / systemScale_;
  Eigen::MatrixX2d x = lu_.solve(rhs);  // O(#P²)
  x.topRows(np) /= systemScale_;
  x.bottomRows(3) *= systemScale_;
  return x;
}

Eigen::MatrixX2d ThinPlateSpline::solve(const Eigen::MatrixX2d& targets) const {
  return product(kernel_, coefficients(targets));  // O(#V·#P)
}

}  // namespace deform

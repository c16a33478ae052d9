#pragma once
/// Point pins as hard linear constraints next to a prefactored system: a
/// point pin of a solved component asks Σ_k b_k x_{c_k} = target for its
/// triangle's corners c_k and barycentric weights b_k. The deformers keep
/// factoring one positive definite matrix for a pin set and solve the
/// constrained problem exactly by the Schur complement of the constraints:
///
///   min ½ xᵀQx − bᵀx  s.t.  C x = d:   y = Q⁻¹b,  x = y − W S⁻¹ (C y − d),
///   W = Q⁻¹Cᵀ (one back-substitution per point pin, at pin time), S = C W.
///
/// Q is the system matrix plus w CᵀC, which is zero on the constraints' plane
/// and so changes no minimiser, but makes Q positive definite in a component
/// whose pins are all points (a Laplacian alone leaves its translation free).
/// Internal to core.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "core/base/errors.h"
#include "core/methods/pin_roles.h"

namespace deform::pinning {

/// Applies an in-place solve of two columns at a time (as the factored
/// systems solve x and y together) to every column of B.
template <class Solve2>
void solveInPairs(Eigen::MatrixXd& B, Solve2&& solve) {
  Eigen::MatrixX2d pair(B.rows(), 2);
  for (Eigen::Index j = 0; j < B.cols(); j += 2) {
    const bool two = j + 1 < B.cols();
    pair.col(0) = B.col(j);
    if (two)
      pair.col(1) = B.col(j + 1);
    else
      pair.col(1).setZero();
    solve(pair);
    B.col(j) = pair.col(0);
    if (two) B.col(j + 1) = pair.col(1);
  }
}

namespace detail {
inline double realPart(double v) { return v; }
inline double realPart(const std::complex<double>& v) { return v.real(); }
inline double conjugate(double v) { return v; }
inline std::complex<double> conjugate(const std::complex<double>& v) { return std::conj(v); }
}  // namespace detail

/// Cholesky S = L Lᴴ of a Hermitian positive semidefinite matrix (real or
/// complex), row by row. A row whose pivot is at rounding level (at most
/// 1e-10 of its diagonal entry, or a diagonal entry ≤ 0) depends on the rows
/// before it: it is left out, its row of L zero, so that solveCholesky gives
/// it a zero multiplier. O(n³).
/// @return the rows left out, ascending
template <class Dense>
std::vector<int> choleskyLeavingOut(const Dense& S, Dense& L) {
  using Scalar = typename Dense::Scalar;
  const Eigen::Index n = S.rows();
  L = Dense::Zero(n, n);
  std::vector<int> left;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < i; ++j) {
      if (L(j, j) == Scalar(0)) continue;
      Scalar sum = S(i, j);
      for (Eigen::Index k = 0; k < j; ++k) sum -= L(i, k) * detail::conjugate(L(j, k));
      L(i, j) = sum / L(j, j);
    }
    const double diagonal = detail::realPart(S(i, i));
    double pivot = diagonal;
    for (Eigen::Index k = 0; k < i; ++k) pivot -= std::norm(L(i, k));
    if (diagonal > 0 && pivot > 1e-10 * diagonal) {
      L(i, i) = std::sqrt(pivot);
    } else {
      L.row(i).setZero();
      left.push_back(static_cast<int>(i));
    }
  }
  return left;
}

/// B ← S⁻¹B over the rows choleskyLeavingOut kept (L its factor), and 0 on
/// the rows it left out.
template <class Dense, class M>
void solveCholesky(const Dense& L, M& B) {
  using Scalar = typename Dense::Scalar;
  const Eigen::Index n = L.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (L(i, i) == Scalar(0)) {
      B.row(i).setZero();
      continue;
    }
    for (Eigen::Index k = 0; k < i; ++k) B.row(i) -= L(i, k) * B.row(k);
    B.row(i) /= L(i, i);
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {
    if (L(i, i) == Scalar(0)) continue;
    for (Eigen::Index k = i + 1; k < n; ++k) B.row(i) -= detail::conjugate(L(k, i)) * B.row(k);
    B.row(i) /= detail::conjugate(L(i, i));
  }
}

/// The point pins of solved components, by their corners' roles.
struct PointConstraints {
  struct Row {
    int pin = -1;  // index into PinRoles::pins
    int corners[3] = {-1, -1, -1};
    double weights[3] = {0, 0, 0};
  };
  std::vector<Row> rows;

  /// Most point pins one pin set may have: each costs a back-substitution at
  /// pin time and a dense column of #free doubles.
  static constexpr int kMaxPoints = 128;

  /// @throws InvalidInput ("i": more than kMaxPoints point pins)
  explicit PointConstraints(const PinRoles& roles) {
    const Mesh2& mesh = *roles.rest;
    for (size_t p = 0; p < roles.pins.size(); ++p) {
      const MeshPin& pin = roles.pins[p];
      if (pin.isVertex() || !roles.solved(mesh.triangles(pin.triangle, 0))) continue;
      if (static_cast<int>(rows.size()) == kMaxPoints)
        throw InvalidInput("at most " + std::to_string(kMaxPoints) +
                               " pins of a pin set may be points (name vertices for more)",
                           std::to_string(p));
      Row row;
      row.pin = static_cast<int>(p);
      for (int k = 0; k < 3; ++k) {
        row.corners[k] = mesh.triangles(pin.triangle, k);
        row.weights[k] = pin.barycentric[k];
      }
      rows.push_back(row);
    }
  }
  bool empty() const { return rows.empty(); }
  int size() const { return static_cast<int>(rows.size()); }

  /// Calls add(a, b, w·b_a·b_b) for every corner pair (a, b) of every row,
  /// both orders: the triplets of w CᵀC over vertices. The two entries of a
  /// pair get the same value, so a symmetric matrix stays symmetric to the bit.
  template <class Add>
  void penalty(double w, Add&& add) const {
    for (const Row& row : rows)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) add(row.corners[a], row.corners[b], w * (row.weights[a] * row.weights[b]));
  }

  /// C X over a full pose (#V×k): each row's point.
  template <class Pose>
  Eigen::Matrix<typename Pose::Scalar, Eigen::Dynamic, Pose::ColsAtCompileTime> points(
      const Pose& X) const {
    Eigen::Matrix<typename Pose::Scalar, Eigen::Dynamic, Pose::ColsAtCompileTime> out(size(), X.cols());
    out.setZero();
    for (int r = 0; r < size(); ++r)
      for (int k = 0; k < 3; ++k) out.row(r) += rows[r].weights[k] * X.row(rows[r].corners[k]);
    return out;
  }
};

/// The Schur complement of the constraints for one factored matrix:
/// W = Q⁻¹C_fᵀ over the free variables and the Cholesky factor of
/// S = C_f W, for real or complex (Hermitian) Q.
template <class Scalar>
class ConstraintSchur {
 public:
  using Dense = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

  ConstraintSchur() = default;

  /// @param constraints  the rows
  /// @param freeIndex    vertex → free variable, −1 when known
  /// @param solve        solves Q Z = B in place for an nf×k block
  /// @throws InvalidInput ("i") naming the first point pin that other pins
  ///         already hold: a point between pinned vertices, say
  template <class Solve>
  ConstraintSchur(const PointConstraints& constraints, const std::vector<int>& freeIndex, int nf,
                  Solve&& solve)
      : m_(constraints.size()) {
    if (m_ == 0) return;
    free_.resize(m_);
    for (int r = 0; r < m_; ++r)
      for (int k = 0; k < 3; ++k) {
        const int f = freeIndex[constraints.rows[r].corners[k]];
        if (f >= 0 && constraints.rows[r].weights[k] != 0)
          free_[r].push_back({f, constraints.rows[r].weights[k]});
      }
    W_.setZero(nf, m_);
    for (int r = 0; r < m_; ++r)
      for (const auto& [f, w] : free_[r]) W_(f, r) = w;
    solve(W_);
    Dense S = Dense::Zero(m_, m_);
    for (int r = 0; r < m_; ++r)
      for (const auto& [f, w] : free_[r]) S.row(r) += w * W_.row(f);
    factor(S, constraints);
    Dense G = Dense::Zero(m_, m_);  // C_f C_fᵀ
    for (int r = 0; r < m_; ++r)
      for (const auto& [f, w] : free_[r])
        for (int q = 0; q < m_; ++q)
          for (const auto& [g, v] : free_[q])
            if (g == f) G(r, q) += w * v;
    gramInverse_ = G.ldlt().solve(Dense::Identity(m_, m_));
  }

  bool empty() const { return m_ == 0; }
  int size() const { return m_; }
  /// W = Q⁻¹C_fᵀ, nf×m: column r is the response of the free variables to row r.
  const Dense& responses() const { return W_; }
  /// Row r's free part: (free variable, weight) pairs.
  const std::vector<std::pair<int, double>>& freeRow(int r) const { return free_[r]; }

  /// C_f x: the free part of each row at free positions x (nf×k).
  template <class M>
  Eigen::Matrix<Scalar, Eigen::Dynamic, M::ColsAtCompileTime> freeProduct(const M& x) const {
    Eigen::Matrix<Scalar, Eigen::Dynamic, M::ColsAtCompileTime> out(m_, x.cols());
    out.setZero();
    for (int r = 0; r < m_; ++r)
      for (const auto& [f, w] : free_[r]) out.row(r) += w * x.row(f);
    return out;
  }
  /// x ← x − W S⁻¹ r: the Q-smallest change of x that lowers C_f x by r (m×k).
  template <class M, class R>
  void correct(M& x, const R& r) const {
    if (m_ == 0) return;
    Eigen::Matrix<Scalar, Eigen::Dynamic, M::ColsAtCompileTime> lambda = r;
    solveS(lambda);
    x.noalias() -= W_ * lambda;
  }
  /// y ← the constrained minimiser from the unconstrained one y = Q⁻¹b,
  /// keeping C_f x as it is at free positions `current` (which satisfy the
  /// constraints).
  template <class M>
  void keepConstraints(M& y, const M& current) const {
    if (m_ == 0) return;
    correct(y, (freeProduct(y) - freeProduct(current)).eval());
  }
  /// g ← g less its part along the constraints' normals (the Euclidean
  /// projection on C_f g = 0): a gradient without the constraints' forces,
  /// zero at a constrained minimum.
  template <class M>
  void removeNormals(M& g) const {
    if (m_ == 0) return;
    const Eigen::Matrix<Scalar, Eigen::Dynamic, M::ColsAtCompileTime> mu =
        gramInverse_ * freeProduct(g);
    for (int r = 0; r < m_; ++r)
      for (const auto& [f, w] : free_[r]) g.row(f) -= w * mu.row(r);
  }
  /// r ← its projection on C_f r = 0 in Q's metric (a step that keeps the constraints).
  template <class M>
  void project(M& r) const {
    if (m_ == 0) return;
    correct(r, freeProduct(r).eval());
  }

 private:
  /// The Cholesky factor of S; a row at rounding level depends on the rows
  /// before it, which leaves that point pin held by the others.
  void factor(const Dense& S, const PointConstraints& constraints) {
    const std::vector<int> left = choleskyLeavingOut(S, L_);
    if (!left.empty())
      throw InvalidInput(
          "the point is already held by the other pins (it lies between pinned vertices, "
          "or other points pinned in its triangles fix it)",
          std::to_string(constraints.rows[left.front()].pin));
  }
  /// B ← S⁻¹B with S = L Lᴴ.
  template <class M>
  void solveS(M& B) const {
    solveCholesky(L_, B);
  }

  int m_ = 0;
  std::vector<std::vector<std::pair<int, double>>> free_;
  Dense W_, L_;
  Dense gramInverse_;  // (C_f C_fᵀ)⁻¹, m×m
};

}  // namespace deform::pinning

#include "core/methods/two_step_arap.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdint>
#include <memory>
#include <mutex>
#include <numeric>
#include <string>
#include <utility>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/methods/arap.h"
#include "core/methods/pin_roles.h"
#include "core/methods/point_constraints.h"
#include "core/numeric/spd_solver.h"

namespace deform {
namespace {

using pinning::kParallelThreshold;

/// Pins closer than this times the bounding diagonal share a rest position.
constexpr double kCoincidentPins = 1e-12;

/// Step 1 works with complex coordinates z = x + i y: a rotation by 90° is a
/// multiplication by i, so each 2×2 block α I + β R90 of E1 is the complex
/// number α + iβ, and E1 = zᴴ H z with H Hermitian, of the Laplacian's
/// sparsity: half the unknowns and a quarter of the fill of the equivalent
/// real 2·#free system.
using Complex = std::complex<double>;

/// One weighted squared residual of E1: weight · |Σ_c m_c z_c|².
struct Term {
  int count = 0;
  int v[6];
  Complex m[6];
  double weight = 1;

  void add(int vertex, Complex coefficient) {
    v[count] = vertex;
    m[count] = coefficient;
    ++count;
  }
  double value(const Eigen::MatrixX2d& U) const {
    Complex r = 0;
    for (int c = 0; c < count; ++c) r += m[c] * Complex(U(v[c], 0), U(v[c], 1));
    return weight * std::norm(r);
  }
};

/// The term of corner k of triangle t: its distance from where the opposite
/// edge (i, j) puts it, z_k − (z_i + (x + iy)(z_j − z_i)), with (x, y) the
/// rest corner's coordinates in the edge's frame.
Term cornerTerm(const Mesh2& mesh, int t, int k) {
  const int vk = mesh.triangles(t, k), vi = mesh.triangles(t, (k + 1) % 3),
            vj = mesh.triangles(t, (k + 2) % 3);
  const Complex pi(mesh.vertices(vi, 0), mesh.vertices(vi, 1)),
      pj(mesh.vertices(vj, 0), mesh.vertices(vj, 1)),
      pk(mesh.vertices(vk, 0), mesh.vertices(vk, 1));
  // pj ≠ pi: validation rejects degenerate triangles.
  const Complex xy = (pk - pi) / (pj - pi);
  Term term;
  term.add(vk, 1.0);
  term.add(vi, xy - 1.0);
  term.add(vj, -xy);
  return term;
}

/// Adds to `term` the best-fit similarity a + ib of triangle t (the complex
/// s minimising Σ |s p̄_k − z̄_k|² with bars about the centroids), scaled by
/// `sign`: s = Σ conj(p̄_k) z_k / N, N = Σ |p̄_k|². Returns N.
double addSimilarity(const Mesh2& mesh, int t, double sign, Term& term) {
  Complex p[3], centroid = 0;
  for (int k = 0; k < 3; ++k)
    centroid += (p[k] = Complex(mesh.vertices(mesh.triangles(t, k), 0),
                                mesh.vertices(mesh.triangles(t, k), 1)));
  centroid /= 3.0;
  double N = 0;
  for (int k = 0; k < 3; ++k) N += std::norm(p[k] -= centroid);
  for (int k = 0; k < 3; ++k) term.add(mesh.triangles(t, k), (sign / N) * std::conj(p[k]));
  return N;
}

/// The joint term between triangles a and b that share only a vertex: their
/// best-fit similarities should agree. Weighted by their mean N so that it is
/// measured like the corner terms (squared length).
Term jointTerm(const Mesh2& mesh, int a, int b) {
  Term term;
  const double Na = addSimilarity(mesh, a, +1, term), Nb = addSimilarity(mesh, b, -1, term);
  term.weight = 0.5 * (Na + Nb);
  return term;
}

/// For each vertex where the incident triangles form more than one fan
/// (triangles around the vertex joined through edges at it), pairs
/// (a triangle of the first fan, a triangle of each other fan).
std::vector<std::pair<int, int>> findJoints(const Mesh2& mesh, int& jointVertices) {
  const int nv = mesh.vertexCount(), nt = mesh.triangleCount();
  std::vector<int> start(nv + 1, 0);
  for (int t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) ++start[mesh.triangles(t, k) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<int> incident(start[nv]);
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int t = 0; t < nt; ++t)
      for (int k = 0; k < 3; ++k) incident[fill[mesh.triangles(t, k)]++] = t;
  }
  std::vector<std::pair<int, int>> joints;
  jointVertices = 0;
  std::vector<int> parent;
  std::vector<std::pair<int, int>> spokes;  // (other vertex, local triangle)
  for (int s = 0; s < nv; ++s) {
    const int n = start[s + 1] - start[s];
    if (n < 2) continue;
    parent.resize(n);
    std::iota(parent.begin(), parent.end(), 0);
    const auto root = [&](int i) {
      while (parent[i] != i) i = parent[i] = parent[parent[i]];
      return i;
    };
    spokes.clear();
    for (int l = 0; l < n; ++l) {
      const int t = incident[start[s] + l];
      for (int k = 0; k < 3; ++k)
        if (mesh.triangles(t, k) != s) spokes.emplace_back(mesh.triangles(t, k), l);
    }
    std::sort(spokes.begin(), spokes.end());
    for (size_t q = 1; q < spokes.size(); ++q)
      if (spokes[q].first == spokes[q - 1].first)
        parent[root(spokes[q].second)] = root(spokes[q - 1].second);
    const int first = root(0);
    bool joint = false;
    for (int l = 1; l < n; ++l)
      if (root(l) == l && l != first) {
        joints.emplace_back(incident[start[s]], incident[start[s] + l]);
        joint = true;
      }
    jointVertices += joint;
  }
  return joints;
}

/// The rotation maximising Σ uᵀ R v, from a = Σ v·u and b = Σ v×u, as (cos, sin).
inline Eigen::Vector2d fitRotation(double a, double b) {
  const double norm = std::sqrt(a * a + b * b);
  if (!(norm > 0)) return {1, 0};
  return {a / norm, b / norm};
}

/// A triangle of step 2: corners, rest corners about the centroid (for the
/// fit), and per corner the weighted sum of its rest edges A_k =
/// Σ_j w_kj (p_k − p_j), so that corner k adds R_t A_k to the right side.
struct Cell {
  int v[3];
  double px[3], py[3];
  double ax[3], ay[3];
};

}  // namespace

/// The pin roles (free vertices, positions of the others) and both steps'
/// factored systems.
struct TwoStepArapDeformer::Impl : pinning::PinRoles {
  using PinRoles::PinRoles;

  std::vector<std::pair<int, int>> joints;  // triangle pairs of joint terms (all components)
  int jointVertices = 0;

  // Step 1: H_ff z_f = −H_fp z_p in complex coordinates, z_p the pins' targets.
  Eigen::SparseMatrix<Complex, Eigen::RowMajor> Hfp;  // #free × #P
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<Complex>, Eigen::Lower, Eigen::AMDOrdering<int>>
      similarity;  // LDLᴴ of H_ff; solve() is const and keeps no state

  // Step 2: L_ff X_f = b_f(R) − L_fp T.
  std::vector<Cell> cells;                           // triangles of solved components
  std::vector<int> cellTriangle;                     // ... and which triangle each is
  std::vector<int> cornerStart, cornerCell;          // free vertex → its cells, compressed
  std::vector<unsigned char> cornerCorner;           // ... and its corner in each
  Eigen::SparseMatrix<double, Eigen::RowMajor> Lfp;  // #free × #P
  std::unique_ptr<SpdSolver> fitting;

  // Point pins: constraints kept beside both factored systems, whose free
  // blocks carry w C_fᵀC_f (point_constraints.h; constant on the
  // constraints' plane, so no minimiser moves).
  std::unique_ptr<pinning::PointConstraints> points;
  pinning::ConstraintSchur<Complex> similarityPoints;
  pinning::ConstraintSchur<double> fittingPoints;

  /// Adds w C_fᵀC_f's lower triangle to a free block's triplets, w the mean
  /// of the block's diagonal at the points' free corners.
  template <class T>
  void addPointPenalty(std::vector<Eigen::Triplet<T>>& ff, const Eigen::SparseMatrix<T>& block) const {
    double sum = 0;
    int count = 0;
    for (const auto& row : points->rows)
      for (int v : row.corners)
        if (freeIndex[v] >= 0) {
          sum += std::abs(block.coeff(freeIndex[v], freeIndex[v]));
          ++count;
        }
    if (count == 0) return;
    const double w = sum / count;
    points->penalty(w, [&](int a, int b, double value) {
      const int fa = freeIndex[a], fb = freeIndex[b];
      if (fa >= 0 && fb >= 0 && fb <= fa) ff.emplace_back(fa, fb, T(value));
    });
  }
  /// How far the point pins are from their targets in pose X (#points×2).
  Eigen::MatrixX2d pointMiss(const Eigen::MatrixX2d& targets, const Eigen::MatrixX2d& X) const {
    Eigen::MatrixX2d miss = points->points(X);
    for (int r = 0; r < points->size(); ++r) miss.row(r) -= targets.row(points->rows[r].pin);
    return miss;
  }

  // Turning pins: per cell and per vertex, the pin whose rotation it keeps
  // (−1: none); built on the first solve that turns a pin.
  mutable std::once_flag turningOnce;
  mutable std::vector<int> turnPin, turnVertexPin;
  const std::vector<int>& turning() const {
    std::call_once(turningOnce, [this] {
      pinning::TurnRegions regions = pinning::turnRegions(*this, kTurnRadius * boundingDiagonal(*rest));
      turnPin.resize(cells.size());
      for (size_t c = 0; c < cells.size(); ++c) turnPin[c] = regions.trianglePin[cellTriangle[c]];
      turnVertexPin = std::move(regions.vertexPin);
    });
    return turnPin;
  }

  /// A turning pin in step 1: the best-fit similarity of the vertices about
  /// it, s = Σ c_k z_k with c_k = conj(p_k − p̄) / Σ|p_k − p̄|² over its turn
  /// region (p̄ the region's rest centroid), is held to ρ e^{iθ}: the region
  /// turned by the pin's angle θ, at the scale ρ = |s| that step 1 gives it
  /// without the turn. One complex linear constraint per turning pin, solved
  /// with the point pins' by their joint Schur complement, so the factored
  /// matrix stays the pin set's.
  struct TurnRow {
    std::vector<std::pair<int, Complex>> terms;  // (vertex, c_k) over the region
    std::vector<std::pair<int, Complex>> free;   // (free index, c_k) of its free vertices
    Eigen::VectorXcd response;                   // Q⁻¹ c_fᴴ, #free
  };
  /// Turn rows kept at once (the most recently used): each holds #free
  /// complex numbers, 16 MB at a million vertices.
  static constexpr int kKeptTurnRows = kMaxTurningPins;
  mutable std::mutex turnRowsMutex;
  mutable std::vector<std::shared_ptr<const TurnRow>> turnRows;  // per pin, null until its turn
  mutable std::vector<std::uint64_t> turnRowUse;                 // per pin, when last used
  mutable std::uint64_t turnRowUses = 0;

  /// Pin p's turn row (one back-substitution when it is not kept), or
  /// nullptr when its region has no free vertex.
  std::shared_ptr<const TurnRow> turnRow(int p) const {
    turning();
    std::lock_guard<std::mutex> lock(turnRowsMutex);
    if (turnRows.empty()) {
      turnRows.resize(pins.size());
      turnRowUse.assign(pins.size(), 0);
    }
    turnRowUse[p] = ++turnRowUses;
    if (!turnRows[p]) {
      turnRows[p] = buildTurnRow(p);
      int kept = 0, oldest = -1;
      for (size_t q = 0; q < turnRows.size(); ++q)
        if (turnRows[q]) {
          ++kept;
          if (oldest < 0 || turnRowUse[q] < turnRowUse[oldest]) oldest = static_cast<int>(q);
        }
      // A solve holding the dropped row keeps it until it is done.
      if (kept > kKeptTurnRows) turnRows[oldest].reset();
    }
    return turnRows[p]->free.empty() ? nullptr : turnRows[p];
  }
  std::shared_ptr<const TurnRow> buildTurnRow(int p) const {
    auto row = std::make_shared<TurnRow>();
    const auto at = [&](int v) { return Complex(rest->vertices(v, 0), rest->vertices(v, 1)); };
    std::vector<int> region;
    for (int v = 0; v < nv; ++v)
      if (turnVertexPin[v] == p) region.push_back(v);
    Complex centroid = 0;
    for (int v : region) centroid += at(v);
    if (!region.empty()) centroid /= static_cast<double>(region.size());
    double N = 0;
    for (int v : region) N += std::norm(at(v) - centroid);
    if (N > 0)
      for (int v : region) {
        const Complex c = std::conj(at(v) - centroid) / N;
        row->terms.emplace_back(v, c);
        if (freeIndex[v] >= 0) row->free.emplace_back(freeIndex[v], c);
      }
    if (!row->free.empty()) {
      Eigen::VectorXcd b = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(freeVertex.size()));
      for (const auto& [f, c] : row->free) b[f] = std::conj(c);
      row->response = similarity.solve(b);
    }
    return row;
  }

  /// Step 1: the pose minimising E1, with the turning pins' regions turned
  /// (`angles`: none, or one per pin). O(fill of H_ff's factor).
  Eigen::MatrixX2d similarityPose(const Eigen::MatrixX2d& targets,
                                  const std::vector<double>& angles = {}) const {
    Eigen::MatrixX2d X(nv, 2);
    placeKnown(targets, X);
    const int nf = static_cast<int>(freeVertex.size());
    if (nf == 0) return X;
    Eigen::VectorXcd zp(targets.rows());
    for (Eigen::Index p = 0; p < targets.rows(); ++p) zp[p] = Complex(targets(p, 0), targets(p, 1));
    Eigen::VectorXcd zf = similarity.solve(-(Hfp * zp));
    for (int f = 0; f < nf; ++f) X.row(freeVertex[f]) << zf[f].real(), zf[f].imag();
    std::vector<std::pair<std::shared_ptr<const TurnRow>, double>> turns;
    for (size_t p = 0; p < angles.size(); ++p)
      if (!std::isnan(angles[p]))
        if (auto row = turnRow(static_cast<int>(p))) turns.emplace_back(std::move(row), angles[p]);
    if (!similarityPoints.empty()) {
      const Eigen::MatrixX2d miss = pointMiss(targets, X);
      similarityPoints.correct(zf, (miss.col(0).cast<Complex>() + Complex(0, 1) * miss.col(1).cast<Complex>()).eval());
      for (int f = 0; f < nf; ++f) X.row(freeVertex[f]) << zf[f].real(), zf[f].imag();
    }
    if (turns.empty()) return X;
    turn(targets, turns, zf, X);
    for (int f = 0; f < nf; ++f) X.row(freeVertex[f]) << zf[f].real(), zf[f].imag();
    return X;
  }

  /// Moves step 1's minimiser with the point pins on their targets (zf; X:
  /// the same pose in full) to the one that also turns each turning pin's
  /// region by its angle, at the scale it has in X. z ← z − W S⁻¹(C z − d)
  /// over the point rows and the turn rows together (W = Q⁻¹Cᴴ, S = C W),
  /// which is the constrained minimiser from any z that differs from the
  /// unconstrained one by a combination of W's columns; a turn row that the
  /// other rows already decide is left out (pinning::choleskyLeavingOut).
  void turn(const Eigen::MatrixX2d& targets,
            const std::vector<std::pair<std::shared_ptr<const TurnRow>, double>>& turns,
            Eigen::VectorXcd& zf, const Eigen::MatrixX2d& X) const {
    const int m = similarityPoints.size(), k = static_cast<int>(turns.size()), K = m + k;
    Eigen::VectorXcd r(K);
    if (m > 0) {
      const Eigen::MatrixX2d miss = pointMiss(targets, X);
      for (int a = 0; a < m; ++a) r[a] = Complex(miss(a, 0), miss(a, 1));
    }
    for (int j = 0; j < k; ++j) {
      Complex s = 0;
      for (const auto& [v, c] : turns[j].first->terms) s += c * Complex(X(v, 0), X(v, 1));
      const double scale = std::abs(s) > 1e-12 ? std::abs(s) : 1.0;
      r[m + j] = s - std::polar(scale, turns[j].second);
    }
    const auto response = [&](int b, int f) -> Complex {
      return b < m ? similarityPoints.responses()(f, b) : turns[b - m].first->response[f];
    };
    Eigen::MatrixXcd S(K, K);
    for (int a = 0; a < K; ++a)
      for (int b = 0; b < K; ++b) {
        Complex sum = 0;
        if (a < m)
          for (const auto& [f, w] : similarityPoints.freeRow(a)) sum += w * response(b, f);
        else
          for (const auto& [f, c] : turns[a - m].first->free) sum += c * response(b, f);
        S(a, b) = sum;
      }
    Eigen::MatrixXcd L;
    pinning::choleskyLeavingOut(S, L);
    Eigen::VectorXcd lambda = r;
    pinning::solveCholesky(L, lambda);
    if (m > 0) zf.noalias() -= similarityPoints.responses() * lambda.head(m);
    for (int j = 0; j < k; ++j) zf -= lambda[m + j] * turns[j].first->response;
  }

  /// Step 2 from the step-1 pose X (overwritten with the result); cells
  /// about a turning pin keep its rotation (`angles`: none, or one per pin).
  void fit(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X,
           const std::vector<double>& angles = {}) const {
    const int nf = static_cast<int>(freeVertex.size());
    if (nf == 0) return;
    // Rotation of each rest triangle fitted to its step-1 triangle.
    const int nc = static_cast<int>(cells.size());
    std::vector<Eigen::Vector2d> R(nc);
#pragma omp parallel for schedule(static) if (nc > kParallelThreshold)
    for (int c = 0; c < nc; ++c) {
      const Cell& cell = cells[c];
      double a = 0, b = 0;
      for (int k = 0; k < 3; ++k) {
        const double ux = X(cell.v[k], 0), uy = X(cell.v[k], 1);
        a += cell.px[k] * ux + cell.py[k] * uy;
        b += cell.px[k] * uy - cell.py[k] * ux;
      }
      R[c] = fitRotation(a, b);
    }
    if (!angles.empty())
      for (int c = 0; c < nc; ++c) {
        const int p = turning()[c];
        if (p >= 0 && !std::isnan(angles[p])) R[c] = Eigen::Vector2d(std::cos(angles[p]), std::sin(angles[p]));
      }
    Eigen::MatrixX2d rhs = -(Lfp * targets);
#pragma omp parallel for schedule(static) if (nf > kParallelThreshold)
    for (int f = 0; f < nf; ++f) {
      double x = 0, y = 0;
      for (int q = cornerStart[f]; q < cornerStart[f + 1]; ++q) {
        const Eigen::Vector2d& r = R[cornerCell[q]];
        const Cell& cell = cells[cornerCell[q]];
        const int k = cornerCorner[q];
        const double ax = cell.ax[k], ay = cell.ay[k];
        x += r.x() * ax - r.y() * ay;
        y += r.y() * ax + r.x() * ay;
      }
      rhs(f, 0) += x;
      rhs(f, 1) += y;
    }
    fitting->solveInPlace(rhs);
    for (int f = 0; f < nf; ++f) X.row(freeVertex[f]) = rhs.row(f);
    if (fittingPoints.empty()) return;
    fittingPoints.correct(rhs, pointMiss(targets, X));
    for (int f = 0; f < nf; ++f) X.row(freeVertex[f]) = rhs.row(f);
  }

  /// A solved component needs pins at two rest positions at least, or its
  /// rotation is left free; the error names the component's second pin.
  void checkPinSpread(const Mesh2& rest, const MeshReport& report,
                      const std::vector<MeshPin>& pins) const;
  /// Step 1's Hermitian matrix, split by free and pinned columns, factored.
  void buildSimilarityStep(const Mesh2& rest, int np);
  /// Step 2's Laplacian and the cells that feed its right-hand side.
  void buildFittingStep(const Mesh2& rest, int np, const TwoStepArapOptions& options);
};

TwoStepArapDeformer::TwoStepArapDeformer(Mesh2 rest, std::vector<MeshPin> pins,
                                         TwoStepArapOptions options)
    : rest_(std::move(rest)), pins_(std::move(pins)) {
  const auto start = pinning::Clock::now();
  const MeshReport report = validateMesh(rest_);
  // Checks the pins; roles by component: no pin → held at rest; one pin →
  // translated; more → solved.
  auto impl = std::make_unique<Impl>(rest_, report, pins_);
  Impl& s = *impl;
  const int np = static_cast<int>(pins_.size());
  s.checkPinSpread(rest_, report, pins_);
  s.points = std::make_unique<pinning::PointConstraints>(s);
  s.joints = findJoints(rest_, s.jointVertices);

  s.buildSimilarityStep(rest_, np);
  s.buildFittingStep(rest_, np, options);

  impl_ = std::move(impl);
  precomputeMs_ = pinning::msSince(start);
}

TwoStepArapDeformer::~TwoStepArapDeformer() = default;

void TwoStepArapDeformer::Impl::checkPinSpread(const Mesh2& rest, const MeshReport& report,
                                               const std::vector<MeshPin>& pins) const {
  const Impl& s = *this;
  const int np = static_cast<int>(pins.size());
  const int ncomp = report.componentCount;
  std::vector<int> secondPin(ncomp, -1);
  std::vector<char> spread(ncomp, 0);  // pins at two or more rest positions
  const double coincident = kCoincidentPins * boundingDiagonal(rest);
  for (int p = 0; p < np; ++p) {
    const int c = pins[p].component(rest, report);
    if (c < 0 || p == s.firstPin[c]) continue;
    if (secondPin[c] < 0) secondPin[c] = p;
    if ((pins[p].rest(rest) - pins[s.firstPin[c]].rest(rest)).norm() > coincident) spread[c] = 1;
  }
  for (int c = 0; c < ncomp; ++c)
    if (s.pinsInComponent[c] >= 2 && !spread[c])
      throw InvalidInput(
          "all pins of a component share one rest position, which leaves its rotation free",
          std::to_string(secondPin[c]));
}

void TwoStepArapDeformer::Impl::buildSimilarityStep(const Mesh2& rest, int np) {
  // Step 1: H = Σ_terms w m mᴴ (entry (a, b) = w conj(m_a) m_b), summed per
  // triangle first to keep the triplet list short, split into free and pinned
  // columns; lower triangle of the free block only.
  Impl& s = *this;
  const int nf = static_cast<int>(freeVertex.size());
  const auto& F = rest.triangles;
  std::vector<Eigen::Triplet<Complex>> ff, fp;
  ff.reserve(6 * static_cast<size_t>(rest.triangleCount()));
  const auto assemble = [&](const Term* terms, int count) {
    const Term& shape = terms[0];  // all terms share the vertices, in order
    for (int a = 0; a < shape.count; ++a) {
      const int fa = s.freeIndex[shape.v[a]];
      if (fa < 0) continue;
      for (int b = 0; b < shape.count; ++b) {
        const int fb = s.freeIndex[shape.v[b]];
        if (fb > fa) continue;
        Complex h = 0;
        for (int q = 0; q < count; ++q)
          h += terms[q].weight * std::conj(terms[q].m[a]) * terms[q].m[b];
        if (fb >= 0)
          ff.emplace_back(fa, fb, h);
        else
          fp.emplace_back(fa, s.pinOfVertex[shape.v[b]], h);
      }
    }
  };
  for (int t = 0; t < rest.triangleCount(); ++t) {
    if (!s.solved(F(t, 0))) continue;
    // The three corner terms, each re-indexed to corners (0, 1, 2).
    Term terms[3];
    for (int k = 0; k < 3; ++k) {
      const Term corner = cornerTerm(rest, t, k);
      terms[k].count = 3;
      for (int c = 0; c < 3; ++c) {
        const int at = (k + c) % 3;  // corner term lists corners k, k+1, k+2
        terms[k].v[at] = corner.v[c];
        terms[k].m[at] = corner.m[c];
      }
    }
    assemble(terms, 3);
  }
  for (const auto& [a, b] : s.joints)
    if (s.solved(F(a, 0))) {
      const Term joint = jointTerm(rest, a, b);
      assemble(&joint, 1);
    }
  Eigen::SparseMatrix<Complex> Hff(nf, nf);
  Hff.setFromTriplets(ff.begin(), ff.end());
  if (!s.points->empty()) {
    s.addPointPenalty(ff, Hff);
    Hff.setFromTriplets(ff.begin(), ff.end());
  }
  s.Hfp.resize(nf, np);
  s.Hfp.setFromTriplets(fp.begin(), fp.end());
  if (nf > 0) {
    s.similarity.compute(Hff);
    if (s.similarity.info() != Eigen::Success)
      throw NumericalFailure("the step-1 LDLᴴ factorization failed");
    // A pivot at rounding level relative to the matrix means a singular matrix.
    const double largest = Hff.diagonal().cwiseAbs().maxCoeff();
    const Eigen::VectorXcd D = s.similarity.vectorD();
    for (int f = 0; f < nf; ++f)
      if (!(D[f].real() > 1e-13 * largest))
        throw NumericalFailure("the step-1 matrix is not positive definite (pivot " +
                               std::to_string(f) + ")");
    s.similarityPoints = pinning::ConstraintSchur<Complex>(
        *s.points, s.freeIndex, nf, [&](Eigen::MatrixXcd& B) { B = s.similarity.solve(B).eval(); });
  }
}

void TwoStepArapDeformer::Impl::buildFittingStep(const Mesh2& rest, int np,
                                                 const TwoStepArapOptions& options) {
  // Step 2: the Laplacian of E2's edge weights (an edge shared by two
  // triangles counts twice), and the cells whose rotations feed its right side.
  Impl& s = *this;
  const int nf = static_cast<int>(freeVertex.size());
  const auto& F = rest.triangles;
  const auto& P = rest.vertices;
  std::vector<Eigen::Triplet<double>> ff, fp;
  // Weight of the edge opposite corner k of triangle t.
  const Eigen::MatrixX3d weight = options.fittingWeights == TwoStepWeights::Cotangent
                                      ? halfCotangents(rest)
                                      : Eigen::MatrixX3d::Ones(rest.triangleCount(), 3);
  s.cornerStart.assign(nf + 1, 0);
  for (int t = 0; t < rest.triangleCount(); ++t) {
    if (!s.solved(F(t, 0))) continue;
    Cell cell;
    double cx = 0, cy = 0;
    for (int k = 0; k < 3; ++k) {
      cell.v[k] = F(t, k);
      cx += P(F(t, k), 0) / 3;
      cy += P(F(t, k), 1) / 3;
    }
    for (int k = 0; k < 3; ++k) {
      cell.px[k] = P(F(t, k), 0) - cx;
      cell.py[k] = P(F(t, k), 1) - cy;
      cell.ax[k] = cell.ay[k] = 0;
      const int fi = s.freeIndex[F(t, k)];
      if (fi >= 0) ++s.cornerStart[fi + 1];
    }
    // Edge k joins corners k+1 and k+2: w (u_i − u_j − R (p_i − p_j)) on both ends.
    for (int k = 0; k < 3; ++k) {
      const int a = (k + 1) % 3, b = (k + 2) % 3;
      const double w = weight(t, k);
      const double ex = P(F(t, a), 0) - P(F(t, b), 0), ey = P(F(t, a), 1) - P(F(t, b), 1);
      cell.ax[a] += w * ex;
      cell.ay[a] += w * ey;
      cell.ax[b] -= w * ex;
      cell.ay[b] -= w * ey;
      for (const auto& [i, j] : {std::pair{a, b}, std::pair{b, a}}) {
        const int fi = s.freeIndex[F(t, i)], fj = s.freeIndex[F(t, j)];
        if (fi < 0) continue;
        ff.emplace_back(fi, fi, w);
        if (fj >= 0) {
          if (fj < fi) ff.emplace_back(fi, fj, -w);
        } else {
          fp.emplace_back(fi, s.pinOfVertex[F(t, j)], -w);
        }
      }
    }
    s.cells.push_back(cell);
    s.cellTriangle.push_back(t);
  }
  std::partial_sum(s.cornerStart.begin(), s.cornerStart.end(), s.cornerStart.begin());
  s.cornerCell.resize(s.cornerStart[nf]);
  s.cornerCorner.resize(s.cornerStart[nf]);
  std::vector<int> fill(s.cornerStart.begin(), s.cornerStart.end() - 1);
  for (size_t c = 0; c < s.cells.size(); ++c) {
    const Cell& cell = s.cells[c];
    for (int k = 0; k < 3; ++k) {
      const int fi = s.freeIndex[cell.v[k]];
      if (fi < 0) continue;
      s.cornerCell[fill[fi]] = static_cast<int>(c);
      s.cornerCorner[fill[fi]] = static_cast<unsigned char>(k);
      ++fill[fi];
    }
  }
  Eigen::SparseMatrix<double> Lff(nf, nf);
  Lff.setFromTriplets(ff.begin(), ff.end());
  if (!s.points->empty()) {
    s.addPointPenalty(ff, Lff);
    Lff.setFromTriplets(ff.begin(), ff.end());
  }
  s.Lfp.resize(nf, np);
  s.Lfp.setFromTriplets(fp.begin(), fp.end());
  s.fitting = std::make_unique<SpdSolver>(Lff);
  if (nf > 0)
    s.fittingPoints = pinning::ConstraintSchur<double>(*s.points, s.freeIndex, nf, [&](Eigen::MatrixXd& B) {
      pinning::solveInPairs(B, [&](Eigen::MatrixX2d& pair) { s.fitting->solveInPlace(pair); });
    });
}

Eigen::MatrixX2d TwoStepArapDeformer::solve(const Eigen::MatrixX2d& targets) const {
  impl_->checkTargets(targets);
  Eigen::MatrixX2d X = impl_->similarityPose(targets);
  impl_->fit(targets, X);
  return X;
}

Eigen::MatrixX2d TwoStepArapDeformer::solveTurning(const Eigen::MatrixX2d& targets,
                                                   const std::vector<double>& angles) const {
  impl_->checkTargets(targets);
  impl_->checkAngles(angles);
  int turning = 0;
  for (size_t p = 0; p < angles.size(); ++p)
    if (!std::isnan(angles[p]) && ++turning > kMaxTurningPins)
      throw InvalidInput("at most " + std::to_string(kMaxTurningPins) +
                             " pins may turn at once under two-step ARAP",
                         "targets/" + std::to_string(p) + "/angle");
  Eigen::MatrixX2d X = impl_->similarityPose(targets, angles);
  impl_->placeKnown(targets, X, angles);
  impl_->fit(targets, X, angles);
  return X;
}

Eigen::MatrixX2d TwoStepArapDeformer::similarityStep(const Eigen::MatrixX2d& targets) const {
  impl_->checkTargets(targets);
  return impl_->similarityPose(targets);
}

double TwoStepArapDeformer::similarityEnergy(const Eigen::MatrixX2d& pose) const {
  if (pose.rows() != rest_.vertexCount() || !pose.allFinite())
    throw InvalidInput("the pose needs one finite position per vertex", "pose");
  const int nt = rest_.triangleCount();
  double energy = 0;
#pragma omp parallel for schedule(static) reduction(+ : energy) if (nt > kParallelThreshold)
  for (int t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) energy += cornerTerm(rest_, t, k).value(pose);
  for (const auto& [a, b] : impl_->joints) energy += jointTerm(rest_, a, b).value(pose);
  return energy;
}

int TwoStepArapDeformer::freeCount() const { return static_cast<int>(impl_->freeVertex.size()); }

int TwoStepArapDeformer::jointCount() const { return impl_->jointVertices; }

std::string TwoStepArapDeformer::solverName() const {
  return "eigen-amd+ldlt(complex), " + impl_->fitting->name();
}

}  // namespace deform

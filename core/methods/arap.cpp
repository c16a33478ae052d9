#include "core/methods/arap.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCore>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <future>
#include <mutex>
#include <optional>
#include <string>

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/base/idle_pool.h"
#include "core/base/stopwatch.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/decimate.h"
#include "core/mesh/locator.h"
#include "core/methods/pin_roles.h"
#include "core/methods/point_constraints.h"
#include "core/numeric/fixed_rows.h"

namespace deform {
namespace {

using pinning::Clock;
using pinning::kParallelThreshold;
using pinning::msSince;

/// Multi-level solves: meshes with at least this many free vertices get a
/// coarse level with about 1/kCoarsening of the vertices (but no fewer than
/// kCoarseMinimum), which gets its own coarse level by the same rule.
constexpr int kMultiresMinFree = 2000;
constexpr int kCoarsening = 8;
constexpr int kCoarseMinimum = 500;
/// Meshes from which the precomputation builds its cells beside the
/// factorization (deform-bench --precompute, 2-core AMD EPYC): 70–600 ms
/// less at 998,500 vertices (about 2M triangles), the same at 99,382
/// (196,000 triangles), and 9 ms more, half the total, at 9,850, where
/// a third thread costs more than it saves.
constexpr int kCellsBesideMinTriangles = 400000;

/// A cold start's coarse level is solved (itself from its own coarse level)
/// to this many iterations or this relative decrease, then interpolated.
constexpr int kColdCoarseIterations = 100;
constexpr double kColdCoarseTolerance = 1e-5;

/// How long the coarse levels of a warm start's multi-level correction
/// iterate: a level with a coarse level of its own only finishes what that
/// one did; the coarsest, whose iterations cost little, does the
/// far-reaching part (docs/benchmarks.md, "Drags").
constexpr int kCoarseWarmIterations = 3;     // on a level with a coarse level of its own
constexpr int kCoarsestWarmIterations = 30;  // on the coarsest level
constexpr double kCoarseWarmTolerance = 1e-5;  // relative decrease at which a level stops
/// The coarsest level's pose after this many of its iterations competes with
/// its last one (coarseCorrection): measured on the bench bars' drag, 4–5
/// kept the requests after a snap-through at 1–2 fine iterations, where 3
/// left 2 and 10 left 4.
constexpr int kCoarsestEarlyIterations = 5;

/// Best-fit rotation of a cell as (cos, sin).
struct Rotation {
  double c = 1, s = 0;
};

/// The rotation maximising Σ w uᵀ R v, from a = Σ w v·u and b = Σ w v×u.
inline Rotation fitRotation(double a, double b) {
  const double norm = std::sqrt(a * a + b * b);
  if (!(norm > 0)) return {};
  return {a / norm, b / norm};
}

/// One triangle of the elements energy: corners, half-cotangent weights and
/// rest edge vectors (edge k runs from corner k+1 to corner k+2), packed for
/// the local step.
struct Cell {
  int v[3];
  double w[3];
  double ex[3], ey[3];
};

/// The energy of a cell's deformed edges (ux, uy) for rotation r.
inline double edgesEnergy(const Cell& cell, const double* ux, const double* uy, const Rotation& r) {
  double e = 0;
  for (int k = 0; k < 3; ++k) {
    const double dx = ux[k] - (r.c * cell.ex[k] - r.s * cell.ey[k]);
    const double dy = uy[k] - (r.s * cell.ex[k] + r.c * cell.ey[k]);
    e += cell.w[k] * (dx * dx + dy * dy);
  }
  return e;
}

/// A cell's deformed edge vectors at positions (x, y).
inline void cellEdges(const Cell& cell, const double* x, const double* y, double* ux, double* uy) {
  for (int k = 0; k < 3; ++k) {
    const int i = cell.v[(k + 1) % 3], j = cell.v[(k + 2) % 3];
    ux[k] = x[j] - x[i];
    uy[k] = y[j] - y[i];
  }
}

/// A cell's energy at positions (x, y) for a given rotation.
inline double cellEnergyWith(const Cell& cell, const double* x, const double* y, const Rotation& r) {
  double ux[3], uy[3];
  cellEdges(cell, x, y, ux, uy);
  return edgesEnergy(cell, ux, uy, r);
}

/// a = Σ w v·u and b = Σ w v×u over a cell's rest edges v and deformed edges
/// u: its best-fit rotation is (a, b)/‖(a, b)‖ (fitRotation).
inline void fitTerms(const Cell& cell, const double* ux, const double* uy, double& a, double& b) {
  a = b = 0;
  for (int k = 0; k < 3; ++k) {
    a += cell.w[k] * (cell.ex[k] * ux[k] + cell.ey[k] * uy[k]);
    b += cell.w[k] * (cell.ex[k] * uy[k] - cell.ey[k] * ux[k]);
  }
}

/// A cell's energy at positions (x, y) with its best-fit rotation, which goes to r.
inline double cellEnergy(const Cell& cell, const double* x, const double* y, Rotation& r) {
  double ux[3], uy[3], a, b;
  cellEdges(cell, x, y, ux, uy);
  fitTerms(cell, ux, uy, a, b);
  r = fitRotation(a, b);
  return edgesEnergy(cell, ux, uy, r);
}

/// What a solve minimises: the energy's kind, and the turning pins' angles
/// (null, or one per pin in radians, NaN for a pin that does not turn), with
/// their rotations worked out once for the solve's local steps. Compares
/// equal to its kind.
struct Energy {
  ArapEnergy kind;
  const std::vector<double>* angles = nullptr;
  std::vector<Rotation> held;  // per pin, when angles: its rotation (unused for NaN)
  Energy(ArapEnergy k, const std::vector<double>* a = nullptr)  // NOLINT: a kind is an energy
      : kind(k), angles(a && !a->empty() ? a : nullptr) {
    if (!angles) return;
    held.resize(angles->size());
    for (size_t p = 0; p < held.size(); ++p)
      if (!std::isnan((*angles)[p])) held[p] = {std::cos((*angles)[p]), std::sin((*angles)[p])};
  }
  bool operator==(ArapEnergy k) const { return kind == k; }
  /// Whether pin p turns (then `held[p]` is its rotation).
  bool turns(int p) const { return angles && !std::isnan((*angles)[p]); }
};

/// a·b over n doubles (defined with the other vector kernels below).
double dot(const double* a, const double* b, Eigen::Index n);

/// Energies below this are a rigid pose to rounding error.
double negligibleEnergy(const Mesh2& rest) {
  const double diagonal = boundingDiagonal(rest);
  return 1e-28 * std::max(1.0, diagonal * diagonal);
}

/// Records an accepted iteration that lowered the energy from E to next;
/// returns true when the relative decrease meets the tolerance (converged).
bool recordIteration(ArapResult& result, double& E, double next, double tolerance) {
  const double decrease = E - next;
  E = next;
  result.energy.push_back(E);
  ++result.iterations;
  result.relativeChange = E + decrease > 0 ? decrease / (E + decrease) : 0;
  result.converged = decrease <= tolerance * (E + decrease);
  return result.converged;
}

/// Anderson acceleration of x ← G(x) over a window of m previous iterates,
/// with the Gram matrix of the residual differences kept up to date
/// incrementally: O(m·n) per step.
class Anderson {
 public:
  Anderson(Eigen::Index n, int window) : m_(std::max(1, window)) {
    dG_.resize(n, m_);
    dF_.resize(n, m_);
    gram_.setZero(m_, m_);
  }

  /// Takes g = G(x) and f = g − x; returns the next iterate.
  Eigen::VectorXd step(const Eigen::VectorXd& g, const Eigen::VectorXd& f) {
    if (hasPrevious_) {
      const int slot = next_;
      dG_.col(slot) = g - gPrev_;
      dF_.col(slot) = f - fPrev_;
      next_ = (next_ + 1) % m_;
      count_ = std::min(count_ + 1, m_);
      for (int j = 0; j < m_; ++j)
        if (j == slot || isUsed(j)) gram_(slot, j) = gram_(j, slot) = dF_.col(slot).dot(dF_.col(j));
    }
    gPrev_ = g;
    fPrev_ = f;
    hasPrevious_ = true;
    if (count_ == 0) return g;
    // θ = argmin ‖f − ΔF θ‖ over the used columns, lightly regularised.
    Eigen::MatrixXd A(count_, count_);
    Eigen::VectorXd rhs(count_);
    std::vector<int> cols;
    for (int j = 0; j < m_; ++j)
      if (isUsed(j)) cols.push_back(j);
    for (int a = 0; a < count_; ++a) {
      rhs[a] = dF_.col(cols[a]).dot(f);
      for (int b = 0; b < count_; ++b) A(a, b) = gram_(cols[a], cols[b]);
    }
    const double scale = A.diagonal().maxCoeff();
    if (!(scale > 0)) return g;
    A.diagonal().array() += 1e-10 * scale;
    const Eigen::VectorXd theta = A.ldlt().solve(rhs);
    if (!theta.allFinite()) return g;
    Eigen::VectorXd x = g;
    for (int a = 0; a < count_; ++a) x -= theta[a] * dG_.col(cols[a]);
    return x;
  }

 private:
  bool isUsed(int j) const {
    // The used slots are the `count_` most recently written ones.
    const int age = (next_ - 1 - j + 2 * m_) % m_;
    return age < count_;
  }

  int m_;
  int count_ = 0, next_ = 0;
  bool hasPrevious_ = false;
  Eigen::MatrixXd dG_, dF_, gram_;
  Eigen::VectorXd gPrev_, fPrev_;
};

/// Reserves room for n elements of a still empty vector, advised as huge pages.
template <class T>
void reserveHuge(std::vector<T>& v, int n) {
  v.reserve(static_cast<std::size_t>(n));
  adviseHugePages(v.data(), sizeof(T) * static_cast<std::size_t>(n));
}

/// The off-diagonal weights w_ij = −L_ij of a cotangent Laplacian, by row.
/// L is exactly symmetric, so its columns are W's rows: the arrays are
/// copied, less the diagonal, not re-sorted. O(nnz).
Eigen::SparseMatrix<double, Eigen::RowMajor> offDiagonalWeights(
    const Eigen::SparseMatrix<double>& L) {
  const Eigen::Index n = L.outerSize();
  Eigen::SparseMatrix<double, Eigen::RowMajor> W(L.rows(), L.cols());
  W.resizeNonZeros(L.nonZeros());
  adviseSparseHugePages(W, L.nonZeros());
  Eigen::Index nnz = 0;
  W.outerIndexPtr()[0] = 0;
  for (Eigen::Index col = 0; col < n; ++col) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, col); it; ++it)
      if (it.row() != col) {
        W.innerIndexPtr()[nnz] = static_cast<int>(it.row());
        W.valuePtr()[nnz] = -it.value();
        ++nnz;
      }
    W.outerIndexPtr()[col + 1] = static_cast<int>(nnz);
  }
  W.resizeNonZeros(nnz);
  return W;
}

/// The arrays of a solve, kept by the deformer between solves: L-BFGS's
/// curvature pairs (s, y), 2·#free × history each; the iterates, their trial
/// points and gradients, the gradient's right-hand side and the known
/// vertices' term, #free×2; the trial pose and a competing start (the coarse
/// guess of a cold start, the rigid fit of a warm one), #V×2; the rotations of the pose and of the trial. Allocated afresh, they
/// were most of a session's first solve's page faults (3,100 of 3,900 at
/// 99,382 vertices), which at several µs each on virtual machines made that
/// solve twice as slow as the next; and a server that hands freed memory
/// back between drags would fault them in again. Made and written with the
/// precomputation (the large ones advised as huge pages), they stay mapped.
/// A solve swaps buffers with its caller's pose and rotations, so what it
/// gives back is written memory of the same sizes. (The answer and its warm
/// state's gradient leave with the result.)
struct SolveWorkspace {
  Eigen::MatrixXd S, Y;
  Eigen::MatrixX2d xf, g, gNew, r, trial, rhs, bKnown;
  Eigen::MatrixX2d trialX, guess;
  std::vector<Rotation> R, trialR;

  SolveWorkspace(Eigen::Index free, Eigen::Index vertices, std::size_t cells, int history)
      : S(2 * free, history), Y(2 * free, history) {
    for (Eigen::MatrixXd* m : {&S, &Y}) {
      adviseHugePages(m->data(), sizeof(double) * static_cast<std::size_t>(m->size()));
      m->setZero();
    }
    for (Eigen::MatrixX2d* m : {&xf, &g, &gNew, &r, &trial, &rhs, &bKnown}) written(*m, free);
    for (Eigen::MatrixX2d* m : {&trialX, &guess}) written(*m, vertices);
    for (std::vector<Rotation>* v : {&R, &trialR}) {
      reserveHuge(*v, static_cast<int>(cells));
      v->resize(cells);
    }
  }
  bool fits(Eigen::Index free, int history) const {
    return S.rows() == 2 * free && S.cols() == history;
  }

 private:
  static void written(Eigen::MatrixX2d& m, Eigen::Index rows) {
    m.resize(rows, 2);
    adviseHugePages(m.data(), sizeof(double) * static_cast<std::size_t>(m.size()));
    m.setZero();
  }
};

}  // namespace

struct ArapWarmState {
  std::uint64_t deformer;  // Impl::serial of the deformer that answered
  ArapEnergy energy;
  std::vector<double> pinAngles;
  Eigen::MatrixX2d gradient;  // #free×2: ∇E at the answer, its pins where they were

  /// Whether a solve of deformer `serial` with these options may use it.
  bool fits(std::uint64_t serial, const ArapSolveOptions& options) const {
    if (deformer != serial || energy != options.energy ||
        pinAngles.size() != options.pinAngles.size())
      return false;
    for (size_t p = 0; p < pinAngles.size(); ++p) {
      const double a = pinAngles[p], b = options.pinAngles[p];
      if (!(a == b || (std::isnan(a) && std::isnan(b)))) return false;
    }
    return true;
  }
};

/// The pin roles (free vertices, positions of the others) and what the
/// solves need besides.
struct ArapDeformer::Impl : pinning::PinRoles {
  using PinRoles::PinRoles;

  /// Below this energy a pose is rigid to rounding error (negligibleEnergy
  /// of the rest mesh, worked out once: an O(#V) pass per solve otherwise).
  double negligible = 0;
  /// The rest mesh's bounding diagonal.
  double diagonal = 0;

  /// Tells this deformer's warm states from any other's.
  const std::uint64_t serial = [] {
    static std::atomic<std::uint64_t> next{0};
    return ++next;
  }();

  /// Idle solve workspaces (at most two; more concurrent solves free
  /// theirs): the first is made by the precomputation.
  mutable IdlePool<SolveWorkspace> workspaces{2};
  using WorkspaceLease = IdlePool<SolveWorkspace>::Lease;
  /// A workspace for `history` pairs, for one solve.
  WorkspaceLease lease(int history) const {
    const auto nf = static_cast<Eigen::Index>(freeVertex.size());
    return workspaces.lease([&](const SolveWorkspace& w) { return w.fits(nf, history); },
                            [&] { return std::make_unique<SolveWorkspace>(nf, nv, cells.size(), history); });
  }

  // Elements energy: the triangles of solved components, their half-cotangent
  // edge weights, rest edge vectors (edge k runs corner k+1 → k+2), and per
  // corner the vector A with b_i = Σ_corners R_t A.
  std::vector<int> cellTriangles;
  std::vector<Cell> cells;
  std::vector<int> knownCells;  // cells with a vertex that is not free
  // Vertex → (cell triangle, corner) incidences for free vertices, compressed.
  std::vector<int> cornerStart;               // #free+1
  std::vector<int> cornerCell;                // cell triangle index
  std::vector<Eigen::Vector2d> cornerVector;  // A for that corner

  // The cotangent Laplacian, kept for the spokes energy and built at
  // construction anyway.
  Eigen::SparseMatrix<double> laplacian;
  // Spokes energy: the Laplacian's off-diagonal by row (symmetric), and the
  // vertices of solved components. Built on the first spokes-energy call
  // (once, thread-safe): the default elements energy needs neither.
  struct Spokes {
    std::vector<int> vertices;
    Eigen::SparseMatrix<double, Eigen::RowMajor> W;  // w_ij ≥ or < 0, zero diagonal
  };
  mutable std::once_flag spokesOnce;
  mutable std::unique_ptr<const Spokes> spokesData;
  const Spokes& spokes() const {
    std::call_once(spokesOnce, [this] {
      auto built = std::make_unique<Spokes>();
      Eigen::SparseMatrix<double, Eigen::RowMajor> W = offDiagonalWeights(laplacian);
      built->W.swap(W);  // Eigen's sparse matrices copy on assignment
      for (int v = 0; v < nv; ++v)
        if (solved(v)) built->vertices.push_back(v);
      spokesData = std::move(built);
    });
    return *spokesData;
  }

  // Global step.
  // L split by free and pinned vertices, L_ff factored.
  std::unique_ptr<FixedRowsSolver> system;

  /// The cells of the solved components' triangles (cotangent weights and
  /// rest edges), and per free vertex the cells' corners that touch it.
  void buildCells(const Mesh2& rest, const Eigen::MatrixX3d& halfCot);
  /// Whether triangle t is a cell: it belongs to a solved component.
  bool isCell(const Mesh2& rest, int t) const { return solved(rest.triangles(t, 0)); }
  /// The largest groups of mesh-adjacent pins (pinGroups), from the Laplacian's pattern.
  void findPinGroups();

  /// L-BFGS iterations from X (energy E, rotations R), in place. With `tau`
  /// (#free×2) it minimises E(x) − Σ_f τ_f·x_f instead, as a coarse level of
  /// a multi-level cycle does, and E is that value. With `early`, the pose
  /// after kCoarsestEarlyIterations iterations is copied there (left empty
  /// when the iterations stop sooner).
  /// `workspace`: the solve's, for options.history pairs; null takes one.
  void lbfgs(const Energy& type, const ArapSolveOptions& options, const Eigen::MatrixX2d& bKnown,
             Eigen::MatrixX2d& X, std::vector<Rotation>& R, double& E, ArapResult& result,
             const Eigen::MatrixX2d* tau = nullptr, Eigen::MatrixX2d* early = nullptr,
             SolveWorkspace* workspace = nullptr) const;
  /// ∇E = 2 (L_ff x_f − rhs(R(x))) at free positions x with their rotations,
  /// by the envelope theorem over the rotations.
  /// `rhs`, when given, is the #free×2 buffer it computes rhs(R) in.
  void gradient(const Energy& type, const Eigen::MatrixX2d& bKnown, const Eigen::MatrixX2d& x,
                const std::vector<Rotation>& rot, Eigen::MatrixX2d& g,
                Eigen::MatrixX2d* rhs = nullptr) const;

  /// The elements energy of a pose whose cells without a known vertex are
  /// rigid (the rest pose moved rigidly, known rows placed): the sum over
  /// knownCells only, which is all of it up to rounding.
  double knownCellsEnergy(const Eigen::MatrixX2d& X) const {
    double energy = 0;
    Rotation r;
    for (int c : knownCells) energy += cellEnergy(cells[c], X.col(0).data(), X.col(1).data(), r);
    return energy;
  }

  /// Local step: best-fit rotation per cell for pose X; returns the energy.
  double local(const Eigen::MatrixX2d& X, const Energy& type, std::vector<Rotation>& R) const {
    double energy = 0;
    if (type == ArapEnergy::Elements) {
      const int nc = static_cast<int>(cells.size());
      R.resize(nc);
      const double* x = X.col(0).data();
      const double* y = X.col(1).data();
#pragma omp parallel for schedule(static) reduction(+ : energy) if (nc > kParallelThreshold)
      for (int c = 0; c < nc; ++c) energy += cellEnergy(cells[c], x, y, R[c]);
      if (type.angles)
        for (const auto& [c, p] : turning().cells) {
          if (!type.turns(p)) continue;
          const Rotation& held = type.held[p];
          energy += cellEnergyWith(cells[c], x, y, held) - cellEnergyWith(cells[c], x, y, R[c]);
          R[c] = held;
        }
    } else {
      R.assign(nv, Rotation{});
      const Spokes& spoke = spokes();
      const auto& W = spoke.W;
      const int ns = static_cast<int>(spoke.vertices.size());
      const auto& P = rest->vertices;
#pragma omp parallel for schedule(static) reduction(+ : energy) if (ns > kParallelThreshold)
      for (int s = 0; s < ns; ++s) {
        const int i = spoke.vertices[s];
        double a = 0, b = 0;
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(W, i); it; ++it) {
          const int j = static_cast<int>(it.col());
          const Eigen::Vector2d v = P.row(i) - P.row(j), u = X.row(i) - X.row(j);
          a += it.value() * v.dot(u);
          b += it.value() * (v.x() * u.y() - v.y() * u.x());
        }
        R[i] = fitRotation(a, b);
        energy += spokeEnergy(X, i, R[i]);
      }
      if (type.angles)
        for (const auto& [i, p] : turning().vertices) {
          if (!type.turns(p)) continue;
          const Rotation& held = type.held[p];
          energy += spokeEnergy(X, i, held) - spokeEnergy(X, i, R[i]);
          R[i] = held;
        }
    }
    return energy;
  }
  /// The spokes energy of vertex i's cell at pose X for rotation r.
  double spokeEnergy(const Eigen::MatrixX2d& X, int i, const Rotation& r) const {
    const auto& W = spokes().W;
    const auto& P = rest->vertices;
    double e = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(W, i); it; ++it) {
      const int j = static_cast<int>(it.col());
      const Eigen::Vector2d v = P.row(i) - P.row(j), u = X.row(i) - X.row(j);
      const Eigen::Vector2d d(u.x() - (r.c * v.x() - r.s * v.y()),
                              u.y() - (r.s * v.x() + r.c * v.y()));
      e += it.value() * d.squaredNorm();
    }
    return e;
  }

  /// The cells (elements energy) and vertices (spokes) that keep a turning
  /// pin's rotation, each with that pin (pinning::turnRegions within
  /// kTurnRadius). Built on the first solve that turns a pin (once,
  /// thread-safe).
  struct Turning {
    std::vector<std::pair<int, int>> cells, vertices;
  };
  mutable std::once_flag turningOnce;
  mutable std::unique_ptr<const Turning> turningData;
  const Turning& turning() const {
    std::call_once(turningOnce, [this] { turningData = buildTurning(); });
    return *turningData;
  }
  std::unique_ptr<const Turning> buildTurning() const;
  /// The Laplacian plus w CᵀC for the point pins (and sets w).
  Eigen::SparseMatrix<double> systemMatrix();

  // Point pins as constraints beside the factored system (point_constraints.h).
  std::unique_ptr<pinning::PointConstraints> points;
  pinning::ConstraintSchur<double> schur;
  double penaltyWeight = 0;  // w of the system's w CᵀC term

  /// The known vertices' part of the global step's right-hand side, so that
  /// L_ff x_f = rhs(R) − knownTerm(X) is the global step: L_fk X_known, less
  /// the w C_fᵀ (C X) that the constraints' term adds to L_ff x_f + L_fk X_k,
  /// which makes ∇E exact at any pose (see gradient).
  Eigen::MatrixX2d knownTerm(const Eigen::MatrixX2d& X) const {
    Eigen::MatrixX2d b;
    knownTerm(X, b);
    return b;
  }
  /// The same into `b` (resized to #free×2 if it is not).
  void knownTerm(const Eigen::MatrixX2d& X, Eigen::MatrixX2d& b) const {
    b.resize(system->coupling().rows(), 2);
    b.noalias() = system->coupling() * X;
    if (points->empty()) return;
    const Eigen::MatrixX2d cx = points->points(X);
    for (int r = 0; r < points->size(); ++r)
      for (int k = 0; k < 3; ++k) {
        const int f = freeIndex[points->rows[r].corners[k]];
        if (f >= 0) b.row(f) -= penaltyWeight * points->rows[r].weights[k] * cx.row(r);
      }
  }
  /// Places the known rows of X for these targets (placeKnown), then moves
  /// its free rows by the smallest change, in the Laplacian's metric, that
  /// puts the point pins on their targets.
  void place(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X, const Energy& type) const {
    placeKnown(targets, X, type.angles ? *type.angles : std::vector<double>{});
    if (schur.empty()) return;
    Eigen::MatrixX2d miss = points->points(X);
    for (int r = 0; r < points->size(); ++r) miss.row(r) -= targets.row(points->rows[r].pin);
    Eigen::MatrixX2d xf = gatherFree(X);
    schur.correct(xf, miss);
    scatterFree(xf, X);
  }
  /// Every pin's position in pose X (#P×2).
  Eigen::MatrixX2d pinPositions(const Eigen::MatrixX2d& X) const {
    Eigen::MatrixX2d at(static_cast<Eigen::Index>(pins.size()), 2);
    for (size_t p = 0; p < pins.size(); ++p) at.row(static_cast<Eigen::Index>(p)) = pins[p].at(*rest, X);
    return at;
  }
  /// L_ff⁻¹ B in place, then held to the constraints as they are at free
  /// positions `current`.
  void solveKeeping(Eigen::MatrixX2d& B, const Eigen::MatrixX2d& current) const {
    system->solveInPlace(B);
    schur.keepConstraints(B, current);
  }

  /// Global step: free positions minimising the energy for rotations R,
  /// given bKnown = knownTerm(X) and the point pins where they are at free
  /// positions `current`. Returns #free×2.
  Eigen::MatrixX2d global(const Energy& type, const std::vector<Rotation>& R,
                          const Eigen::MatrixX2d& bKnown, const Eigen::MatrixX2d& current) const {
    Eigen::MatrixX2d rhs = rightHandSide(type, R, bKnown);
    solveKeeping(rhs, current);
    return rhs;
  }

  /// b_f(R) − L_fk X_known: the global step solves L_ff x_f = this.
  Eigen::MatrixX2d rightHandSide(const Energy& type, const std::vector<Rotation>& R,
                                 const Eigen::MatrixX2d& bKnown) const {
    Eigen::MatrixX2d rhs;
    rightHandSide(type, R, bKnown, rhs);
    return rhs;
  }
  /// The same into `rhs` (resized to #free×2 if it is not).
  void rightHandSide(const Energy& type, const std::vector<Rotation>& R,
                     const Eigen::MatrixX2d& bKnown, Eigen::MatrixX2d& rhs) const {
    const int nf = static_cast<int>(freeVertex.size());
    rhs.resize(nf, 2);
    if (type == ArapEnergy::Elements) {
#pragma omp parallel for schedule(static) if (nf > kParallelThreshold)
      for (int f = 0; f < nf; ++f) {
        double x = 0, y = 0;
        for (int p = cornerStart[f]; p < cornerStart[f + 1]; ++p) {
          const Rotation& r = R[cornerCell[p]];
          const Eigen::Vector2d& A = cornerVector[p];
          x += r.c * A.x() - r.s * A.y();
          y += r.s * A.x() + r.c * A.y();
        }
        rhs(f, 0) = x - bKnown(f, 0);
        rhs(f, 1) = y - bKnown(f, 1);
      }
    } else {
      const auto& W = spokes().W;
      const auto& P = rest->vertices;
#pragma omp parallel for schedule(static) if (nf > kParallelThreshold)
      for (int f = 0; f < nf; ++f) {
        const int i = freeVertex[f];
        double x = 0, y = 0;
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(W, i); it; ++it) {
          const int j = static_cast<int>(it.col());
          const double c = 0.5 * it.value() * (R[i].c + R[j].c);
          const double s = 0.5 * it.value() * (R[i].s + R[j].s);
          const double vx = P(i, 0) - P(j, 0), vy = P(i, 1) - P(j, 1);
          x += c * vx - s * vy;
          y += s * vx + c * vy;
        }
        rhs(f, 0) = x - bKnown(f, 0);
        rhs(f, 1) = y - bKnown(f, 1);
      }
    }
  }

  /// The rigid motion that best fits a set of pins to their targets
  /// (Procrustes): x ↦ targetMean + R (x − restMean).
  struct PinFit {
    Eigen::Vector2d restMean, targetMean;
    Rotation rotation;
  };
  PinFit fitPins(const std::vector<int>& pinIndices, const Eigen::MatrixX2d& targets) const {
    PinFit fit{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), {}};
    for (int p : pinIndices) {
      fit.restMean += pins[p].rest(*rest);
      fit.targetMean += targets.row(p).transpose();
    }
    fit.restMean /= static_cast<double>(pinIndices.size());
    fit.targetMean /= static_cast<double>(pinIndices.size());
    double a = 0, b = 0;
    for (int p : pinIndices) {
      const Eigen::Vector2d v = pins[p].rest(*rest) - fit.restMean;
      const Eigen::Vector2d u = targets.row(p).transpose() - fit.targetMean;
      a += v.dot(u);
      b += v.x() * u.y() - v.y() * u.x();
    }
    fit.rotation = fitRotation(a, b);
    return fit;
  }

  /// Cold-start pose: each solved component moved by the rigid motion that
  /// best fits its pins, so a rigid drag is reproduced at once.
  void rigidGuess(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X) const {
    for (size_t c = 0; c < componentPins.size(); ++c) {
      if (componentPins[c].size() < 2) continue;
      const PinFit fit = fitPins(componentPins[c], targets);
      const Rotation& r = fit.rotation;
      for (int v : componentFree[c]) {
        const Eigen::Vector2d d = rest->vertices.row(v).transpose() - fit.restMean;
        X(v, 0) = fit.targetMean.x() + r.c * d.x() - r.s * d.y();
        X(v, 1) = fit.targetMean.y() + r.s * d.x() + r.c * d.y();
      }
    }
  }
  /// Whether the targets move every solved component's pins rigidly (to a
  /// billionth of the rest diagonal), each turning pin turned as its
  /// component: then the rest pose moved by rigidGuess is the exact answer.
  /// O(#pins).
  bool pinsMovedRigidly(const Eigen::MatrixX2d& targets, const Energy& type) const {
    const double tolerance = 1e-9 * std::max(1.0, diagonal);
    for (const std::vector<int>& group : componentPins) {
      if (group.size() < 2) continue;
      const PinFit fit = fitPins(group, targets);
      const Rotation& r = fit.rotation;
      for (int p : group) {
        const Eigen::Vector2d d = pins[p].rest(*rest) - fit.restMean;
        const Eigen::Vector2d moved(fit.targetMean.x() + r.c * d.x() - r.s * d.y(),
                                    fit.targetMean.y() + r.s * d.x() + r.c * d.y());
        if ((moved - targets.row(p).transpose()).norm() > tolerance) return false;
        if (!type.turns(p)) continue;
        const Rotation& held = type.held[p];
        const double sinDifference = held.s * r.c - held.c * r.s;
        const double cosDifference = held.c * r.c + held.s * r.s;
        if (std::abs(sinDifference) > 1e-9 || cosDifference < 0) return false;
      }
    }
    return true;
  }
  /// Candidate starting poses for a cold start, besides the rigid fit: for
  /// each of the largest groups of mesh-adjacent pins, the global step with
  /// every cell turned by that group's best-fit rotation (the pose the shape
  /// would take if it all turned like that part of it). The lowest-energy
  /// candidate wins. Costs one solve and one local step per group.
  void bestGuess(const Energy& type, const Eigen::MatrixX2d& targets, const Eigen::MatrixX2d& bKnown,
                 Eigen::MatrixX2d& X, double& E, std::vector<Rotation>& R) const {
    std::vector<Rotation> trialR;
    Eigen::MatrixX2d trial = X;
    const Eigen::MatrixX2d current = gatherFree(X);
    for (const std::vector<int>& group : pinGroups) {
      const Rotation r = fitPins(group, targets).rotation;
      const std::vector<Rotation> uniform(type == ArapEnergy::Elements ? cells.size() : nv, r);
      scatterFree(global(type, uniform, bKnown, current), trial);
      const double trialE = local(trial, type, trialR);
      if (trialE < E) {
        E = trialE;
        X = trial;
        std::swap(R, trialR);
      }
    }
  }
  /// A pose's energy and its cells' best-fit rotations, as `local` gives them.
  struct Scored {
    double energy = NAN;
    std::vector<Rotation> rotations;
  };
  /// The coarse level of a multi-resolution cold start: a decimated copy of
  /// the mesh with the same pins, and where each fine vertex lies in it.
  struct CoarseLevel {
    std::unique_ptr<ArapDeformer> deformer;
    std::vector<MeshLocation> where;  // per free vertex, in the coarse rest mesh
    std::vector<int> fineVertex;      // per coarse vertex, the fine vertex it is
  };
  /// Built by the constructor, beside the factorization; null when the mesh
  /// is too small to gain.
  const CoarseLevel* coarseLevel() const { return coarse.get(); }
  std::unique_ptr<const CoarseLevel> buildCoarseLevel() const {
    if (static_cast<int>(freeVertex.size()) < kMultiresMinFree) return nullptr;
    // The coarse mesh keeps the pinned vertices and the corners of pinned
    // points; a point pin is the same point on it.
    std::vector<int> kept;
    for (const MeshPin& pin : pins)
      if (pin.isVertex())
        kept.push_back(pin.vertex);
      else
        for (int k = 0; k < 3; ++k) kept.push_back(rest->triangles(pin.triangle, k));
    std::sort(kept.begin(), kept.end());
    kept.erase(std::unique(kept.begin(), kept.end()), kept.end());
    CoarseMesh c = decimate(*rest, kept, std::max(kCoarseMinimum, nv / kCoarsening));
    if (c.mesh.vertexCount() > nv / 2) return nullptr;
    std::vector<int> coarseIndex(nv, -1);
    for (size_t i = 0; i < c.fineVertex.size(); ++i)
      coarseIndex[c.fineVertex[i]] = static_cast<int>(i);
    auto level = std::make_unique<CoarseLevel>();
    level->fineVertex = c.fineVertex;
    try {
      std::vector<PinSpec> specs(pins.size());
      for (size_t p = 0; p < pins.size(); ++p)
        if (pins[p].isVertex())
          specs[p].vertex = coarseIndex[pins[p].vertex];
        else
          specs[p].point = pins[p].rest(*rest);
      const MeshReport report = validateMesh(c.mesh);
      std::vector<MeshPin> coarsePins = resolvePins(c.mesh, report, specs);
      level->deformer =
          std::make_unique<ArapDeformer>(std::move(c.mesh), report, std::move(coarsePins));
    } catch (const std::exception&) {
      return nullptr;  // a coarse mesh the solver cannot use: solve without it
    }
    const PointLocator locator(level->deformer->rest());
    level->where.reserve(freeVertex.size());
    for (int v : freeVertex) level->where.push_back(locator.locate(rest->vertices.row(v)));
    return level;
  }
  /// Candidate start from the coarse level's solution, interpolated.
  bool coarseGuess(const Energy& type, const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X, double& E,
                   std::vector<Rotation>& R, SolveWorkspace& workspace) const {
    const CoarseLevel* level = coarseLevel();
    if (!level) return false;
    ArapSolveOptions options;
    options.energy = type.kind;
    if (type.angles) options.pinAngles = *type.angles;
    options.maxIterations = kColdCoarseIterations;
    options.tolerance = kColdCoarseTolerance;
    const ArapResult coarseResult = level->deformer->solve(targets, options);
    Eigen::MatrixX2d& trial = workspace.guess;
    trial = X;
    prolong(*level, coarseResult.vertices, workspace.xf);
    scatterFree(workspace.xf, trial);
    place(targets, trial, type);
    std::vector<Rotation>& trialR = workspace.trialR;
    const double trialE = local(trial, type, trialR);
    if (!(trialE < E)) return false;
    E = trialE;
    std::swap(X, trial);
    std::swap(R, trialR);
    return true;
  }
  /// The fine free vertices interpolated from a coarse pose, into `xf`
  /// (resized to #free×2 if it is not).
  void prolong(const CoarseLevel& level, const Eigen::MatrixX2d& coarsePose, Eigen::MatrixX2d& xf) const {
    const auto& CF = level.deformer->rest().triangles;
    xf.resize(static_cast<Eigen::Index>(freeVertex.size()), 2);
    for (size_t f = 0; f < freeVertex.size(); ++f) {
      const MeshLocation& at = level.where[f];
      xf.row(f) = at.barycentric[0] * coarsePose.row(CF(at.triangle, 0)) +
                  at.barycentric[1] * coarsePose.row(CF(at.triangle, 1)) +
                  at.barycentric[2] * coarsePose.row(CF(at.triangle, 2));
    }
  }
  /// Adds to X's free rows a coarse change (#coarse V×2) interpolated, as
  /// `prolong` does, without a temporary of the fine level's size.
  void addProlonged(const CoarseLevel& level, const Eigen::MatrixX2d& coarseDelta,
                    Eigen::MatrixX2d& X) const {
    const auto& CF = level.deformer->rest().triangles;
    for (size_t f = 0; f < freeVertex.size(); ++f) {
      const MeshLocation& at = level.where[f];
      X.row(freeVertex[f]) += at.barycentric[0] * coarseDelta.row(CF(at.triangle, 0)) +
                              at.barycentric[1] * coarseDelta.row(CF(at.triangle, 1)) +
                              at.barycentric[2] * coarseDelta.row(CF(at.triangle, 2));
    }
  }
  /// Pᵀ g: a gradient on the free vertices carried to the coarse level's
  /// free vertices by the transpose of `prolong` (#coarse free×2).
  Eigen::MatrixX2d restrictGradient(const CoarseLevel& level, const Eigen::MatrixX2d& g) const {
    const Impl& c = *level.deformer->impl_;
    const auto& CF = level.deformer->rest().triangles;
    Eigen::MatrixX2d out = Eigen::MatrixX2d::Zero(static_cast<Eigen::Index>(c.freeVertex.size()), 2);
    for (size_t f = 0; f < freeVertex.size(); ++f) {
      const MeshLocation& at = level.where[f];
      for (int k = 0; k < 3; ++k) {
        const int cf = c.freeIndex[CF(at.triangle, k)];
        if (cf >= 0) out.row(cf) += at.barycentric[k] * g.row(static_cast<Eigen::Index>(f));
      }
    }
    return out;
  }
  /// A coarse-grid correction of X towards `targets` (the full
  /// approximation scheme of nonlinear multigrid). X is a pose with its known
  /// rows where they were (a drag's previous answer, its pins on their old
  /// targets), g the gradient there of what this level minimises (the energy,
  /// less its linear term on a coarse level), and c₀ X's coarse vertices. The
  /// coarse level minimises its own energy with its pins on the new targets
  /// less a linear term, E_c(c) − τ·c with τ = ∇E_c(c₀) − Pᵀg, so that c₀ is
  /// as far from the coarse minimum as X is from this level's: the coarse
  /// level's own discretisation error does not enter, and what X has not yet
  /// converged (a snap to another shape, say) the coarse level carries on.
  /// The coarse level starts from c₀, is corrected the same way by its own
  /// coarse level, and iterates (longest on the coarsest, whose iterations
  /// cost little); X's free vertices then move by the interpolated change of
  /// c, pins included, and its known rows stay as they were. False when there
  /// is no coarse level.
  ///
  /// The coarsest level's answer competes with where it was after
  /// kCoarsestEarlyIterations: after a snap-through the coarse level, stiffer
  /// than this one, may have no minimum near the new shape, and iterating
  /// longer then carries it off towards its own, so that the correction
  /// overshoots. This level decides by what it minimises itself: its energy
  /// with its pins on `targets`, less tau·x when it is a coarse level with a
  /// linear term. Without one, the winner's energy and rotations are left in
  /// `scored` (when given), and X is then placed on `targets` already.
  bool coarseCorrection(const Energy& type, const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X,
                        const Eigen::MatrixX2d& g, const Eigen::MatrixX2d* tau = nullptr,
                        Scored* scored = nullptr) const {
    const CoarseLevel* level = coarseLevel();
    if (!level) return false;
    const Impl& c = *level->deformer->impl_;
    const Eigen::Index ncf = static_cast<Eigen::Index>(c.freeVertex.size());

    Eigen::MatrixX2d start(static_cast<Eigen::Index>(level->fineVertex.size()), 2);
    for (Eigen::Index i = 0; i < start.rows(); ++i) start.row(i) = X.row(level->fineVertex[i]);
    std::vector<Rotation> rot;
    c.local(start, type, rot);
    // Point pins: the coarse level's pins move by what this level's do, from
    // where they are at c₀ (the same point on a coarser mesh is elsewhere),
    // and the point pins' forces leave the gradient (the coarse level's own
    // constraints carry them), so that a converged pose stays converged.
    // Vertex pins are the same vertices on both levels: their targets stay.
    Eigen::MatrixX2d coarseTargets = targets;
    Eigen::MatrixX2d tangent;  // g less the point pins' forces, when there are any
    if (!schur.empty() || !c.schur.empty()) {
      coarseTargets += c.pinPositions(start) - pinPositions(X);
      tangent = g;
      schur.removeNormals(tangent);
    }
    // On the coarse level ∇(E_c − τ·c) at c₀ is Pᵀg itself.
    const Eigen::MatrixX2d cg = restrictGradient(*level, tangent.size() ? tangent : g);
    Eigen::MatrixX2d cTau(ncf, 2);
    c.gradient(type, c.knownTerm(start), c.gatherFree(start), rot, cTau);
    cTau -= cg;

    Eigen::MatrixX2d cX = start;
    c.coarseCorrection(type, coarseTargets, cX, cg, &cTau);
    c.place(coarseTargets, cX, type);
    const Eigen::MatrixX2d cbKnown = c.knownTerm(cX);
    double cE = c.local(cX, type, rot);
    const Eigen::MatrixX2d cxf = c.gatherFree(cX);
    cE -= dot(cTau.data(), cxf.data(), 2 * ncf);
    ArapSolveOptions options;
    options.energy = type.kind;
    options.maxIterations =
        c.coarseLevel() ? kCoarseWarmIterations : kCoarsestWarmIterations;
    options.tolerance = kCoarseWarmTolerance;
    ArapResult scratch;
    Eigen::MatrixX2d early;
    c.lbfgs(type, options, cbKnown, cX, rot, cE, scratch, &cTau, c.coarseLevel() ? nullptr : &early);
    if (early.size() == 0) {
      addProlonged(*level, cX - start, X);
      return true;
    }
    // The two candidates, each placed on this level's targets and scored.
    double best = INFINITY;
    Eigen::MatrixX2d candidate, chosen;
    std::vector<Rotation> candidateR, chosenR;
    for (const Eigen::MatrixX2d* coarsePose : {&early, &cX}) {
      candidate = X;
      addProlonged(*level, *coarsePose - start, candidate);
      place(targets, candidate, type);
      double value = local(candidate, type, candidateR);
      if (tau) {
        const Eigen::MatrixX2d placed = gatherFree(candidate);
        value -= dot(tau->data(), placed.data(), placed.size());
      }
      if (value < best || chosen.size() == 0) {
        best = value;
        chosen = candidate;
        std::swap(chosenR, candidateR);
      }
    }
    X = std::move(chosen);
    if (scored && !tau) *scored = {best, std::move(chosenR)};
    return true;
  }
  std::unique_ptr<const CoarseLevel> coarse;

  std::vector<std::vector<int>> pinGroups;      // largest groups of mesh-adjacent pins
  std::vector<std::vector<int>> componentPins;  // pin indices per component
  std::vector<std::vector<int>> componentFree;  // free vertices per component

  void scatterFree(const Eigen::MatrixX2d& xf, Eigen::MatrixX2d& X) const {
    for (size_t f = 0; f < freeVertex.size(); ++f) X.row(freeVertex[f]) = xf.row(f);
  }
  Eigen::MatrixX2d gatherFree(const Eigen::MatrixX2d& X) const {
    Eigen::MatrixX2d xf;
    gatherFree(X, xf);
    return xf;
  }
  /// The same into `xf` (resized to #free×2 if it is not).
  void gatherFree(const Eigen::MatrixX2d& X, Eigen::MatrixX2d& xf) const {
    xf.resize(static_cast<Eigen::Index>(freeVertex.size()), 2);
    for (size_t f = 0; f < freeVertex.size(); ++f) xf.row(f) = X.row(freeVertex[f]);
  }
};

void ArapDeformer::Impl::buildCells(const Mesh2& rest, const Eigen::MatrixX3d& halfCot) {
  Impl& s = *this;
  const auto& F = rest.triangles;
  const auto& P = rest.vertices;
  for (int t = 0; t < rest.triangleCount(); ++t)
    if (s.isCell(rest, t)) s.cellTriangles.push_back(t);
  const int nc = static_cast<int>(s.cellTriangles.size());
  reserveHuge(s.cells, nc);
  s.cells.resize(nc);
  const int nf = static_cast<int>(s.freeVertex.size());
  s.cornerStart.assign(nf + 1, 0);
  for (int c = 0; c < nc; ++c) {
    const int t = s.cellTriangles[c];
    Cell& cell = s.cells[c];
    bool known = false;
    for (int k = 0; k < 3; ++k) {
      cell.v[k] = F(t, k);
      cell.w[k] = halfCot(t, k);
      cell.ex[k] = P(F(t, (k + 2) % 3), 0) - P(F(t, (k + 1) % 3), 0);
      cell.ey[k] = P(F(t, (k + 2) % 3), 1) - P(F(t, (k + 1) % 3), 1);
      const int f = s.freeIndex[F(t, k)];
      if (f >= 0) ++s.cornerStart[f + 1];
      known = known || f < 0;
    }
    if (known) s.knownCells.push_back(c);
  }
  for (int f = 0; f < nf; ++f) s.cornerStart[f + 1] += s.cornerStart[f];
  reserveHuge(s.cornerCell, s.cornerStart[nf]);
  reserveHuge(s.cornerVector, s.cornerStart[nf]);
  s.cornerCell.resize(s.cornerStart[nf]);
  s.cornerVector.resize(s.cornerStart[nf]);
  {
    std::vector<int> fill(s.cornerStart.begin(), s.cornerStart.end() - 1);
    for (int c = 0; c < nc; ++c) {
      const int t = s.cellTriangles[c];
      // Edge k (corner k+1 → k+2) adds +w R v to its head and −w R v to its tail.
      Eigen::Vector2d A[3] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
                              Eigen::Vector2d::Zero()};
      for (int k = 0; k < 3; ++k) {
        const Cell& cell = s.cells[c];
        const Eigen::Vector2d wv = cell.w[k] * Eigen::Vector2d(cell.ex[k], cell.ey[k]);
        A[(k + 2) % 3] += wv;
        A[(k + 1) % 3] -= wv;
      }
      for (int k = 0; k < 3; ++k) {
        const int f = s.freeIndex[F(t, k)];
        if (f < 0) continue;
        s.cornerCell[fill[f]] = c;
        s.cornerVector[fill[f]] = A[k];
        ++fill[f];
      }
    }
  }
}

ArapDeformer::ArapDeformer(Mesh2 rest, std::vector<MeshPin> pins)
    : rest_(std::move(rest)), pins_(std::move(pins)) {
  Stopwatch watch;
  const MeshReport report = validateMesh(rest_);
  timings_.validation = watch.lap();
  precompute(report, watch);
}

ArapDeformer::ArapDeformer(Mesh2 rest, const MeshReport& report, std::vector<MeshPin> pins)
    : rest_(std::move(rest)), pins_(std::move(pins)) {
  Stopwatch watch;
  if (report.vertexComponent.size() != rest_.vertexCount() || report.componentCount < 1)
    throw InvalidInput("the validation report does not match the mesh");
  precompute(report, watch);
}

void ArapDeformer::precompute(const MeshReport& report, Stopwatch& watch) {
  PrecomputeTimings& time = timings_;
  // Checks the pins; roles by component: no pin → held at rest; one pin →
  // translated; more → solved.
  auto impl = std::make_unique<Impl>(rest_, report, pins_);
  Impl& s = *impl;
  s.negligible = negligibleEnergy(rest_);
  s.diagonal = boundingDiagonal(rest_);

  s.componentPins.assign(report.componentCount, {});
  s.componentFree.assign(report.componentCount, {});
  for (size_t p = 0; p < pins_.size(); ++p) {
    const int c = pins_[p].component(rest_, report);
    if (c >= 0) s.componentPins[c].push_back(static_cast<int>(p));
  }
  s.points = std::make_unique<pinning::PointConstraints>(s);
  for (int v : s.freeVertex) s.componentFree[report.vertexComponent[v]].push_back(v);
  time.pinRoles = watch.lap();
  // The coarse levels (decimation, their own factorizations) are built on
  // another thread while this one factors the fine system: on two cores or
  // more they add little to the wall time.
  // The first solve's workspace is made and written beside the factorization
  // too: on the coarse levels' thread, which has time to spare, or with the
  // cells on meshes without coarse levels.
  const auto makeWorkspace = [&s, this] {
    if (s.freeVertex.empty()) return;
    std::size_t cellCount = 0;  // the cells are built on another thread meanwhile
    for (int t = 0; t < rest_.triangleCount(); ++t) cellCount += s.isCell(rest_, t) ? 1 : 0;
    s.workspaces.giveBack(std::make_unique<SolveWorkspace>(
        static_cast<Eigen::Index>(s.freeVertex.size()), s.nv, cellCount,
        ArapSolveOptions{}.history));
  };
  const bool multilevel = static_cast<int>(s.freeVertex.size()) >= kMultiresMinFree;
  std::future<std::unique_ptr<const Impl::CoarseLevel>> coarse;
  if (multilevel)
    coarse = std::async(std::launch::async, [&s, &makeWorkspace] {
      makeWorkspace();
      return s.buildCoarseLevel();
    });

  const Eigen::MatrixX3d halfCot = halfCotangents(rest_);
  time.cells = watch.lap();
  // On large meshes the cells are built on a third thread while this one
  // assembles and factors the global system: neither reads what the other
  // writes, and the factorization, on one core, is the longest part. On
  // smaller ones they are built here, after it.
  std::future<void> cells =
      std::async(rest_.triangleCount() >= kCellsBesideMinTriangles ? std::launch::async
                                                                    : std::launch::deferred,
                 [&] {
                   s.buildCells(rest_, halfCot);
                   if (!multilevel) makeWorkspace();
                 });

  // Laplacian and the global system.
  {
    Eigen::SparseMatrix<double> L = cotangentLaplacian(rest_, halfCot);
    s.laplacian.swap(L);  // Eigen's sparse matrices copy on assignment
  }
  time.laplacian = watch.lap();
  if (s.points->empty()) {
    s.system = std::make_unique<FixedRowsSolver>(s.laplacian, s.freeIndex);
  } else {
    s.system = std::make_unique<FixedRowsSolver>(s.systemMatrix(), s.freeIndex);
  }
  time.factor = s.system->factor().timings();
  const SpdTimings& f = time.factor;
  time.split = watch.lap() - (f.lower + f.ordering + f.permute + f.symbolic + f.numeric + f.keep);
  if (!s.points->empty()) {
    const int nf = static_cast<int>(s.freeVertex.size());
    s.schur = pinning::ConstraintSchur<double>(*s.points, s.freeIndex, nf, [&](Eigen::MatrixXd& B) {
      pinning::solveInPairs(B, [&](Eigen::MatrixX2d& pair) { s.system->solveInPlace(pair); });
    });
  }

  s.findPinGroups();
  time.pinGroups = watch.lap();
  cells.get();
  time.cellsWait = watch.lap();
  if (coarse.valid()) {
    try {
      s.coarse = coarse.get();
    } catch (const std::exception&) {
      s.coarse = nullptr;  // a mesh the decimation cannot coarsen: solve without it
    }
  }
  time.coarseWait = watch.lap();
  impl_ = std::move(impl);
  time.total = watch.total();
}

void ArapDeformer::Impl::findPinGroups() {
  // Groups of pins joined by mesh edges, largest first; isolated pins carry no
  // rotation of their own.
  constexpr size_t kMaxGroups = 4;
  std::vector<char> seen(pins.size(), 0);
  for (size_t p = 0; p < pins.size(); ++p) {
    if (seen[p] || !pins[p].isVertex() || !solved(pins[p].vertex)) continue;
    std::vector<int> group = {static_cast<int>(p)}, stack = {static_cast<int>(p)};
    seen[p] = 1;
    while (!stack.empty()) {
      const int q = stack.back();
      stack.pop_back();
      // L's column of a vertex holds its mesh neighbours (and itself, seen).
      for (Eigen::SparseMatrix<double>::InnerIterator it(laplacian, pins[q].vertex); it; ++it) {
        const int o = pinOfVertex[it.row()];
        if (o >= 0 && !seen[o]) {
          seen[o] = 1;
          group.push_back(o);
          stack.push_back(o);
        }
      }
    }
    if (group.size() >= 2) pinGroups.push_back(std::move(group));
  }
  std::sort(pinGroups.begin(), pinGroups.end(),
            [](const auto& a, const auto& b) { return a.size() > b.size(); });
  if (pinGroups.size() > kMaxGroups) pinGroups.resize(kMaxGroups);
}

ArapDeformer::~ArapDeformer() = default;

int ArapDeformer::freeCount() const { return static_cast<int>(impl_->freeVertex.size()); }

std::string ArapDeformer::solverName() const {
  return impl_->system->factor().name();
}

double ArapDeformer::energy(const Eigen::MatrixX2d& pose, ArapEnergy type,
                            const std::vector<double>& pinAngles) const {
  if (pose.rows() != rest_.vertexCount() || !pose.allFinite())
    throw InvalidInput("the pose needs one finite position per vertex", "pose");
  impl_->checkAngles(pinAngles);
  std::vector<Rotation> R;
  return impl_->local(pose, Energy(type, &pinAngles), R);
}

namespace {

/// A cell's part of the elements energy's Hessian at a pose. With its
/// best-fit rotation the cell's energy is Σ w(‖u‖² + ‖v‖²) − 2‖c‖, c =
/// (Σ w v·u, Σ w v×u) linear in the positions; −2‖c‖ contributes
/// −(2/‖c‖)·φφᵀ, where φ·δ = Σ_k w_k (R v_k) × δu_k is the first-order turn
/// of the cell's best rotation under the change δ (one 2-vector per corner).
struct CurvatureCell {
  double gx[3] = {0, 0, 0}, gy[3] = {0, 0, 0};
  double scale = 0;  // 2/‖c‖; 0 for a cell whose rotation is held, or a collapsed one
};

}  // namespace

ArapCurvature ArapDeformer::lowestCurvature(const Eigen::MatrixX2d& pose, int steps,
                                            const std::vector<double>& pinAngles) const {
  const Impl& s = *impl_;
  if (pose.rows() != rest_.vertexCount() || !pose.allFinite())
    throw InvalidInput("the pose needs one finite position per vertex", "pose");
  if (steps < 1) throw InvalidInput("the Lanczos steps must be ≥ 1", "steps");
  s.checkAngles(pinAngles);
  const Energy type(ArapEnergy::Elements, &pinAngles);
  ArapCurvature out;
  out.direction = Eigen::MatrixX2d::Zero(s.nv, 2);
  const int nf = static_cast<int>(s.freeVertex.size());
  if (nf == 0) return out;

  std::vector<CurvatureCell> terms(s.cells.size());
  std::vector<char> held(s.cells.size(), 0);
  if (type.angles)
    for (const auto& [c, p] : s.turning().cells)
      if (type.turns(p)) held[c] = 1;
  const double* x = pose.col(0).data();
  const double* y = pose.col(1).data();
  for (size_t c = 0; c < s.cells.size(); ++c) {
    if (held[c]) continue;
    const Cell& cell = s.cells[c];
    double ux[3], uy[3], a, b;
    cellEdges(cell, x, y, ux, uy);
    fitTerms(cell, ux, uy, a, b);
    const double norm = std::hypot(a, b);
    if (!(norm > 0)) continue;
    const Rotation r{a / norm, b / norm};
    CurvatureCell& term = terms[c];
    term.scale = 2 / norm;
    for (int k = 0; k < 3; ++k) {
      // perp(R v_k) = (−(R v)_y, (R v)_x), added at the edge's head, taken at its tail.
      const double px = -cell.w[k] * (r.s * cell.ex[k] + r.c * cell.ey[k]);
      const double py = cell.w[k] * (r.c * cell.ex[k] - r.s * cell.ey[k]);
      term.gx[(k + 2) % 3] += px;
      term.gy[(k + 2) % 3] += py;
      term.gx[(k + 1) % 3] -= px;
      term.gy[(k + 1) % 3] -= py;
    }
  }
  const auto& L = s.system->freeBlock();
  const auto metric = [&](const Eigen::MatrixX2d& v) { return Eigen::MatrixX2d(2 * (L * v)); };
  const auto hessian = [&](const Eigen::MatrixX2d& v) {
    Eigen::MatrixX2d h = metric(v);
    for (size_t c = 0; c < s.cells.size(); ++c) {
      const CurvatureCell& term = terms[c];
      if (term.scale == 0) continue;
      int f[3];
      double phi = 0;
      for (int k = 0; k < 3; ++k) {
        f[k] = s.freeIndex[s.cells[c].v[k]];
        if (f[k] >= 0) phi += term.gx[k] * v(f[k], 0) + term.gy[k] * v(f[k], 1);
      }
      const double weight = term.scale * phi;
      for (int k = 0; k < 3; ++k)
        if (f[k] >= 0) {
          h(f[k], 0) -= weight * term.gx[k];
          h(f[k], 1) -= weight * term.gy[k];
        }
    }
    return h;
  };
  // (2L)⁻¹ on the positions that keep the pins, as L-BFGS's initial Hessian.
  const auto inverse = [&](Eigen::MatrixX2d& v) {
    v *= 0.5;
    s.system->solveInPlace(v);
    s.schur.project(v);
  };
  const auto inner = [](const Eigen::MatrixX2d& u, const Eigen::MatrixX2d& v) {
    return (u.array() * v.array()).sum();
  };

  // Lanczos on K = (2L)⁻¹H, self-adjoint in the metric 2L, with full
  // reorthogonalisation; the start is a fixed pseudo-random vector made
  // smooth and admissible by (2L)⁻¹.
  std::vector<Eigen::MatrixX2d> Q;
  std::vector<double> alpha, beta;
  Eigen::MatrixX2d q(nf, 2);
  std::uint64_t state = 0x9e3779b97f4a7c15ull;
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    q.data()[i] = static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5;
  }
  inverse(q);
  double norm = std::sqrt(inner(q, metric(q)));
  if (!(norm > 0)) return out;
  q /= norm;
  for (int j = 0; j < steps; ++j) {
    Q.push_back(q);
    Eigen::MatrixX2d w = hessian(q);
    alpha.push_back(inner(q, w));
    inverse(w);
    for (int pass = 0; pass < 2; ++pass) {
      const Eigen::MatrixX2d Mw = metric(w);
      for (const Eigen::MatrixX2d& qk : Q) w -= inner(qk, Mw) * qk;
    }
    const double b = std::sqrt(std::max(0.0, inner(w, metric(w))));
    beta.push_back(b);
    if (!(b > 1e-14)) break;
    q = w / b;
  }
  const int m = static_cast<int>(alpha.size());
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j < m; ++j) {
    T(j, j) = alpha[j];
    if (j + 1 < m) T(j, j + 1) = T(j + 1, j) = beta[j];
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(T);
  const Eigen::VectorXd ritz = eigen.eigenvectors().col(0);
  Eigen::MatrixX2d d = Eigen::MatrixX2d::Zero(nf, 2);
  for (int j = 0; j < m; ++j) d += ritz[j] * Q[j];
  out.lowest = eigen.eigenvalues()[0];
  out.residual = std::abs(beta[m - 1] * ritz[m - 1]);
  out.steps = m;
  const double largest = d.rowwise().norm().maxCoeff();
  if (largest > 0) d /= largest;
  s.scatterFree(d, out.direction);
  return out;
}

Eigen::SparseMatrix<double> ArapDeformer::Impl::systemMatrix() {
  // w: the mean of the Laplacian's diagonal at the pinned points' corners,
  // so that w CᵀC is of the Laplacian's own scale.
  double sum = 0;
  for (const auto& row : points->rows)
    for (int v : row.corners) sum += laplacian.coeff(v, v);
  penaltyWeight = sum / (3.0 * points->size());
  std::vector<Eigen::Triplet<double>> entries;
  points->penalty(penaltyWeight, [&](int a, int b, double value) { entries.emplace_back(a, b, value); });
  Eigen::SparseMatrix<double> P(nv, nv);
  P.setFromTriplets(entries.begin(), entries.end());
  return laplacian + P;
}

std::unique_ptr<const ArapDeformer::Impl::Turning> ArapDeformer::Impl::buildTurning() const {
  const pinning::TurnRegions regions = pinning::turnRegions(*this, kTurnRadius * boundingDiagonal(*rest));
  auto turning = std::make_unique<Turning>();
  for (size_t c = 0; c < cells.size(); ++c)
    if (regions.trianglePin[cellTriangles[c]] >= 0)
      turning->cells.push_back({static_cast<int>(c), regions.trianglePin[cellTriangles[c]]});
  for (int v = 0; v < nv; ++v)
    if (regions.vertexPin[v] >= 0) turning->vertices.push_back({v, regions.vertexPin[v]});
  return turning;
}

namespace {

/// Vector kernels for the L-BFGS recursion, parallel on long vectors.
constexpr Eigen::Index kParallelVector = 1 << 15;

double dot(const double* a, const double* b, Eigen::Index n) {
  double sum = 0;
#pragma omp parallel for schedule(static) reduction(+ : sum) if (n > kParallelVector)
  for (Eigen::Index i = 0; i < n; ++i) sum += a[i] * b[i];
  return sum;
}

/// y += alpha x
void axpy(double* y, double alpha, const double* x, Eigen::Index n) {
#pragma omp parallel for schedule(static) if (n > kParallelVector)
  for (Eigen::Index i = 0; i < n; ++i) y[i] += alpha * x[i];
}

/// y += alpha x, then returns z·y: one pass instead of two.
double axpyDot(double* y, double alpha, const double* x, const double* z, Eigen::Index n) {
  double sum = 0;
#pragma omp parallel for schedule(static) reduction(+ : sum) if (n > kParallelVector)
  for (Eigen::Index i = 0; i < n; ++i) {
    y[i] += alpha * x[i];
    sum += z[i] * y[i];
  }
  return sum;
}

/// L-BFGS curvature pairs (s, y) in a ring buffer: column (first + i) % m is
/// the i-th oldest.
struct LbfgsHistory {
  Eigen::Index n;
  int m;
  Eigen::MatrixXd &S, &Y;  // n × m, a workspace's
  std::vector<double> rho, alpha;
  int pairs = 0, first = 0;

  explicit LbfgsHistory(SolveWorkspace& w)
      : n(w.S.rows()), m(static_cast<int>(w.S.cols())), S(w.S), Y(w.Y), rho(m), alpha(m) {}

  int column(int i) const { return (first + i) % m; }

  /// Two-loop recursion, r = H g in place, with H0 = (2 L_ff)⁻¹ held to the
  /// point pins' constraints (`initial` applies L_ff⁻¹ so): with no history
  /// this is exactly the local/global step. The pairs' s keep the
  /// constraints, so every direction does. Each update is fused with the
  /// next product, so the recursion makes one pass over the vectors per pair
  /// and loop.
  template <class Initial>
  void apply(Eigen::MatrixX2d& r, const Initial& initial) {
    if (pairs > 0)
      alpha[column(pairs - 1)] =
          rho[column(pairs - 1)] * dot(S.col(column(pairs - 1)).data(), r.data(), n);
    for (int i = pairs - 1; i >= 0; --i) {
      const int c = column(i);
      if (i > 0) {
        const int next = column(i - 1);
        alpha[next] =
            rho[next] * axpyDot(r.data(), -alpha[c], Y.col(c).data(), S.col(next).data(), n);
      } else {
        axpy(r.data(), -alpha[c], Y.col(c).data(), n);
      }
    }
    r *= 0.5;
    initial(r);
    double product = pairs > 0 ? dot(Y.col(column(0)).data(), r.data(), n) : 0;
    for (int i = 0; i < pairs; ++i) {
      const int c = column(i);
      const double beta = rho[c] * product;
      if (i + 1 < pairs)
        product =
            axpyDot(r.data(), alpha[c] - beta, S.col(c).data(), Y.col(column(i + 1)).data(), n);
      else
        axpy(r.data(), alpha[c] - beta, S.col(c).data(), n);
    }
  }

  /// The new pair s = x1 − x0, y = g1 − g0, kept when the curvature is positive.
  void record(const Eigen::MatrixX2d& x1, const Eigen::MatrixX2d& x0, const Eigen::MatrixX2d& g1,
              const Eigen::MatrixX2d& g0) {
    const int c = pairs < m ? (first + pairs) % m : first;
    Eigen::Map<Eigen::VectorXd> sCol(S.col(c).data(), n), yCol(Y.col(c).data(), n);
    sCol = Eigen::Map<const Eigen::VectorXd>(x1.data(), n) -
           Eigen::Map<const Eigen::VectorXd>(x0.data(), n);
    yCol = Eigen::Map<const Eigen::VectorXd>(g1.data(), n) -
           Eigen::Map<const Eigen::VectorXd>(g0.data(), n);
    const double sy = dot(sCol.data(), yCol.data(), n);
    if (sy > 1e-16 * dot(sCol.data(), sCol.data(), n)) {
      rho[c] = 1.0 / sy;
      if (pairs < m)
        ++pairs;
      else
        first = (first + 1) % m;
    }
  }
};

}  // namespace

void ArapDeformer::Impl::gradient(const Energy& type, const Eigen::MatrixX2d& bKnown,
                                  const Eigen::MatrixX2d& x, const std::vector<Rotation>& rot,
                                  Eigen::MatrixX2d& g, Eigen::MatrixX2d* rhsBuffer) const {
  const int nf = static_cast<int>(freeVertex.size());
  Eigen::MatrixX2d own;
  Eigen::MatrixX2d& rhs = rhsBuffer ? *rhsBuffer : own;
  rightHandSide(type, rot, bKnown, rhs);
#pragma omp parallel for schedule(static) if (nf > kParallelThreshold)
  for (int f = 0; f < nf; ++f) {
    double gx = -rhs(f, 0), gy = -rhs(f, 1);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(system->freeBlock(), f); it;
         ++it) {
      gx += it.value() * x(it.col(), 0);
      gy += it.value() * x(it.col(), 1);
    }
    g(f, 0) = 2 * gx;
    g(f, 1) = 2 * gy;
  }
}

void ArapDeformer::Impl::lbfgs(const Energy& type, const ArapSolveOptions& options,
                               const Eigen::MatrixX2d& bKnown, Eigen::MatrixX2d& X,
                               std::vector<Rotation>& R, double& E, ArapResult& result,
                               const Eigen::MatrixX2d* tau, Eigen::MatrixX2d* early,
                               SolveWorkspace* given) const {
  const int nf = static_cast<int>(freeVertex.size());
  const Eigen::Index n = 2 * static_cast<Eigen::Index>(nf);
  constexpr double kArmijo = 1e-4;
  constexpr int kMaxHalvings = 8;
  const int m = std::max(1, options.history);

  std::optional<WorkspaceLease> own;
  if (!given) own.emplace(lease(m));
  SolveWorkspace* const workspace = given ? given : &**own;
  LbfgsHistory history(*workspace);
  // The minimised energy at free positions x: E(x), less τ·x with a linear term.
  const auto energyAt = [&](const Eigen::MatrixX2d& full, const Eigen::MatrixX2d& x,
                            std::vector<Rotation>& rot) {
    const double e = local(full, type, rot);
    return tau ? e - dot(tau->data(), x.data(), n) : e;
  };
  const auto gradientAt = [&](const Eigen::MatrixX2d& x, const std::vector<Rotation>& rot,
                              Eigen::MatrixX2d& grad) {
    gradient(type, bKnown, x, rot, grad, &workspace->rhs);
    if (tau) grad -= *tau;
  };

  Eigen::MatrixX2d &xf = workspace->xf, &g = workspace->g, &gNew = workspace->gNew,
                   &r = workspace->r, &trial = workspace->trial, &trialX = workspace->trialX;
  std::vector<Rotation>& trialR = workspace->trialR;
  gatherFree(X, xf);
  g.resize(nf, 2);  // given away with the last warm state
  gradientAt(xf, R, g);
  trialX = X;
  // With a linear term the energy may be ≤ 0 anywhere: only E(x) = 0 means rigid.
  for (int k = 0; k < options.maxIterations && (tau || E > 0); ++k) {
    auto t0 = Clock::now();
    r = g;
    history.apply(r, [this](Eigen::MatrixX2d& v) {
      system->solveInPlace(v);
      schur.project(v);
    });
    const double slope = -dot(g.data(), r.data(), n);  // along the direction −r
    result.timing.global += msSince(t0);

    t0 = Clock::now();
    double trialE = INFINITY;
    bool accepted = false;
    double step = 1.0;
    for (int halving = 0; slope < 0 && halving < kMaxHalvings; ++halving, step *= 0.5) {
      trial = xf - step * r;
      scatterFree(trial, trialX);
      trialE = energyAt(trialX, trial, trialR);
      if (trialE <= E + kArmijo * step * slope) {
        accepted = true;
        break;
      }
      ++result.rejectedAccelerations;
    }
    if (!accepted) {
      // Fall back to the plain step, which cannot raise the energy, and start
      // the curvature history afresh. (With τ it solves L_ff x = rhs + τ/2.)
      history.pairs = 0;
      trial = rightHandSide(type, R, bKnown);
      if (tau) trial += 0.5 * *tau;
      solveKeeping(trial, xf);
      scatterFree(trial, trialX);
      trialE = energyAt(trialX, trial, trialR);
    }
    result.timing.local += msSince(t0);
    if (trialE > E) {
      // Rounding at convergence: keep the current pose so the energy stays monotone.
      result.converged = true;
      result.relativeChange = 0;
      break;
    }
    gradientAt(trial, trialR, gNew);
    history.record(trial, xf, gNew, g);
    std::swap(xf, trial);
    std::swap(g, gNew);
    std::swap(X, trialX);  // both hold the same known rows
    std::swap(R, trialR);
    if (early && k + 1 == kCoarsestEarlyIterations) *early = X;
    if (!tau) {
      if (recordIteration(result, E, trialE, options.tolerance)) break;
      continue;
    }
    // With τ the decrease is measured against E(x) itself: the value with
    // the linear term may be near 0 or below anywhere.
    const double decrease = E - trialE;
    E = trialE;
    result.energy.push_back(E);
    ++result.iterations;
    if (decrease <= options.tolerance * (E + dot(tau->data(), xf.data(), n))) break;
  }
  if (!tau && E <= 0) {
    result.converged = true;
    result.relativeChange = 0;
  }
  if (!tau)
    result.warmState = std::make_shared<const ArapWarmState>(
        ArapWarmState{serial, options.energy, options.pinAngles, std::move(g)});
}

int ArapDeformer::coarseLevels() const {
  const Impl::CoarseLevel* level = impl_->coarseLevel();
  return level ? 1 + level->deformer->coarseLevels() : 0;
}

Eigen::MatrixX2d ArapDeformer::solve(const Eigen::MatrixX2d& targets) const {
  return solve(targets, ArapSolveOptions{}, nullptr).vertices;
}

Eigen::MatrixX2d ArapDeformer::solveTurning(const Eigen::MatrixX2d& targets,
                                            const std::vector<double>& angles) const {
  ArapSolveOptions options;
  options.pinAngles = angles;
  return solve(targets, options, nullptr).vertices;
}

ArapResult ArapDeformer::solve(const Eigen::MatrixX2d& targets, const ArapSolveOptions& options,
                               const Eigen::MatrixX2d* warmStart,
                               const ArapWarmState* warmState) const {
  const auto start = Clock::now();
  const Impl& s = *impl_;
  s.checkTargets(targets);
  s.checkAngles(options.pinAngles);
  if (options.maxIterations < 0)
    throw InvalidInput("the iteration count must be ≥ 0", "iterations");
  if (!(options.tolerance >= 0)) throw InvalidInput("the tolerance must be ≥ 0", "tolerance");
  if (warmStart && (warmStart->rows() != s.nv || !warmStart->allFinite()))
    throw InvalidInput("the warm start needs one finite position per vertex", "warmStart");

  ArapResult result;
  const int nf = static_cast<int>(s.freeVertex.size());
  const Energy type(options.energy, &options.pinAngles);
  const Impl::WorkspaceLease workspace = s.lease(std::max(1, options.history));
  auto t0 = Clock::now();
  Eigen::MatrixX2d X = warmStart ? *warmStart : rest_.vertices;
  // The warm start is an earlier answer of this deformer, its warm state given.
  const bool ownAnswer = warmStart && warmState && warmState->fits(s.serial, options);
  Impl::Scored scored;
  if (!warmStart) {
    s.rigidGuess(targets, X);
  } else if (nf > 0 && options.coarseWarmStart && s.coarseLevel()) {
    // The multi-level start: X moved by the coarse levels' answer to the
    // targets, from the gradient at X as it was (an earlier answer's, when
    // its warm state comes with it; a pose far from the shape, whose energy
    // overflows, is left to the check below).
    std::vector<Rotation> rot;
    if (ownAnswer) {
      s.coarseCorrection(type, targets, X, warmState->gradient, nullptr, &scored);
    } else if (std::isfinite(s.local(X, type, rot))) {
      Eigen::MatrixX2d g(nf, 2);
      s.gradient(type, s.knownTerm(X), s.gatherFree(X), rot, g);
      s.coarseCorrection(type, targets, X, g, nullptr, &scored);
    }
  }
  // (A pose the correction scored is placed already, and its energy known.)
  const bool known = !std::isnan(scored.energy);
  if (!known) s.place(targets, X, type);
  // Contribution of the known vertices to the free rows: fixed for this solve.
  Eigen::MatrixX2d& bKnown = workspace->bKnown;
  s.knownTerm(X, bKnown);

  std::vector<Rotation>& R = workspace->R;
  if (known) std::swap(R, scored.rotations);
  std::vector<Rotation> trialR;
  double E = known ? scored.energy : s.local(X, type, R);
  // A warm start far from the shape (near the largest double) overflows the
  // energy: it says nothing, so the solve starts as if none were given.
  if (warmStart && !std::isfinite(E)) return solve(targets, options, nullptr);
  if (!warmStart && nf > 0) {
    if (!s.coarseGuess(type, targets, X, E, R, *workspace)) s.bestGuess(type, targets, bKnown, X, E, R);
  } else if (nf > 0 && ((s.schur.empty() && !type.angles) || !ownAnswer || s.pinsMovedRigidly(targets, type))) {
    // A warm start competes with the rest pose moved by the pins' best rigid
    // fit (one local step): when the pins go back to rest, or move rigidly,
    // that pose is the exact answer, which iterating from a far pose would
    // only approach. With point pins or turns that pose costs a whole local
    // step; after an answer of this deformer's own (a drag's previous pose)
    // it is tried only when it is the exact answer.
    Eigen::MatrixX2d& rigid = workspace->guess;
    rigid = rest_.vertices;
    s.rigidGuess(targets, rigid);
    s.place(targets, rigid, type);
    std::vector<Rotation>& rigidR = workspace->trialR;
    // Its cells without a known vertex are rigid, so with the elements
    // energy only the others are summed first (unless point pins or turns
    // moved it off its rigid motion).
    const bool rigidAwayFromKnown = s.schur.empty() && !type.angles;
    if ((type == ArapEnergy::Elements && rigidAwayFromKnown ? s.knownCellsEnergy(rigid) : 0.0) < E) {
      const double rigidE = s.local(rigid, type, rigidR);
      if (rigidE < E) {
        E = rigidE;
        std::swap(X, rigid);
        std::swap(R, rigidR);
      }
    }
  }
  result.timing.initialGuess = msSince(t0);
  result.initialEnergy = E;
  const double negligible = s.negligible;

  if (options.acceleration == ArapAcceleration::Lbfgs && nf > 0) {
    s.lbfgs(type, options, bKnown, X, R, E, result, nullptr, nullptr, &*workspace);
    result.vertices = std::move(X);
    result.timing.total = msSince(start);
    return result;
  }
  const bool accelerate = options.acceleration == ArapAcceleration::Anderson;
  Anderson anderson(2 * static_cast<Eigen::Index>(nf), options.history);
  Eigen::MatrixX2d xf = s.gatherFree(X);
  Eigen::MatrixX2d previous = X;
  for (int k = 0; k < options.maxIterations && nf > 0; ++k) {
    if (E <= negligible) {
      result.converged = true;
      result.relativeChange = 0;
      break;
    }
    t0 = Clock::now();
    const Eigen::MatrixX2d g = s.global(type, R, bKnown, xf);
    result.timing.global += msSince(t0);
    previous = X;
    double trialE = INFINITY;
    t0 = Clock::now();
    if (accelerate) {
      const Eigen::Map<const Eigen::VectorXd> gv(g.data(), g.size());
      const Eigen::Map<const Eigen::VectorXd> xv(xf.data(), xf.size());
      const Eigen::VectorXd next = anderson.step(gv, gv - xv);
      Eigen::MatrixX2d candidate = Eigen::Map<const Eigen::MatrixX2d>(next.data(), nf, 2);
      s.scatterFree(candidate, X);
      trialE = s.local(X, type, trialR);
      if (trialE <= E) {
        xf = std::move(candidate);
      } else {
        // The history is kept: it still describes the iteration well, and
        // dropping it was measured to slow convergence on the bench bar.
        ++result.rejectedAccelerations;
      }
    }
    if (!(trialE <= E)) {
      // The plain step: never raises the energy (up to rounding).
      xf = g;
      s.scatterFree(xf, X);
      trialE = s.local(X, type, trialR);
    }
    result.timing.local += msSince(t0);
    if (trialE > E) {
      // Rounding at convergence: keep the previous pose so the energy stays monotone.
      X = previous;
      result.converged = true;
      result.relativeChange = 0;
      break;
    }
    std::swap(R, trialR);
    if (recordIteration(result, E, trialE, options.tolerance)) break;
  }
  if (nf == 0) {
    result.converged = true;
    result.relativeChange = 0;
  }
  result.vertices = std::move(X);
  result.timing.total = msSince(start);
  return result;
}

}  // namespace deform

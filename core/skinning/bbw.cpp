#include "core/skinning/bbw.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#ifdef DEFORM_HAVE_CHOLMOD
#include <Eigen/CholmodSupport>
#endif
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <string>
#include <vector>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/decimate.h"
#include "core/mesh/delaunay.h"
#include "core/mesh/locator.h"
#include "core/numeric/fixed_rows.h"
#include "core/numeric/spd_solver.h"

#ifdef DEFORM_HAVE_CHOLMOD
// OpenBLAS's thread count, when OpenBLAS is the BLAS CHOLMOD runs on (a weak
// reference: null with any other BLAS).
extern "C" void openblas_set_num_threads(int threads) __attribute__((weak));
#endif

namespace deform {
namespace {

using Clock = std::chrono::steady_clock;
using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// The shared part of all handles' QPs: Q restricted to the free vertices
/// and its coupling to the fixed ones.
struct System {
  std::vector<int> freeVertex;           // free index → vertex
  std::vector<int> freeIndex;            // vertex → free index or −1
  RowMatrix Qff;                         // symmetric, both triangles
  Eigen::SparseMatrix<double> QffLower;  // its lower triangle, column-major
  RowMatrix Qfk;                         // free rows × all columns (free columns zero)
  Eigen::VectorXd diagonal;              // Q_ii over the free vertices
};

#ifdef DEFORM_HAVE_CHOLMOD
using BlockFactor = Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower>;
#else
using BlockFactor = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower>;
#endif

/// One handle's box-constrained QP
///   min f(w) = ½ wᵀ Q_ff w + cᵀ w  subject to 0 ≤ w ≤ 1,
/// by a primal-dual active-set iteration [Hintermüller, Ito & Kunisch 2003]
/// safeguarded by a line search. Each pass predicts the vertices at a bound
/// from the unconstrained step (wᵢ − gᵢ/Qᵢᵢ outside [0, 1]), moves them to
/// it and solves the Newton system of the others exactly: their block of
/// Q_ff is factored (it is smaller than Q_ff by the bound vertices; a
/// pattern shared across passes would keep the bound ones in the fill). The
/// projected step must lower f; when it does not (Q is not an M-matrix, so
/// the plain iteration can cycle), the pass falls back to the projected
/// Newton step of Bertsekas (1982), which holds only the vertices within ε of
/// a bound whose gradient points outward. Few passes from a good start: the
/// caller starts from the QP solution of a coarser mesh.
///
/// The prediction alone moves a bound set's rim by about a ring per pass:
/// Q couples two rings of neighbours, so deep inside a held region the
/// multipliers are zero and only the rim's show the wrong sign. So after the
/// first pass each prediction is corrected on a band around the rims (the
/// vertices within a few Q-neighbourhoods of a held vertex next to a free
/// one): the QP restricted to the band, with every value outside it fixed
/// at the current iterate, is solved by the same method (its blocks are a
/// fraction of the free block's size, so its passes are cheap), and the
/// bound set it ends with replaces the prediction there. The rims then move
/// by up to the band's width per pass of the whole mesh.
class ActiveSetSolver {
 public:
  /// @param bands  correct each prediction on a band around the rims (off
  ///               for the band's own solve)
  ActiveSetSolver(const System& system, const Eigen::VectorXd& c, bool bands = true)
      : s_(system), c_(c), bands_(bands) {}

  struct Outcome {
    int passes = 0;
    double kkt = 0;
  };

  /// Improves w (a start, clamped to [0, 1]) until the KKT residual is at
  /// most `tolerance`. With `boundsKnown` the start's bound set (the vertices
  /// exactly at 0 or 1) is taken as the first pass's prediction.
  Outcome solve(Eigen::VectorXd& w, double tolerance, int maxPasses,
                const std::function<bool()>& cancelled, bool boundsKnown) {
    Outcome out;
    const Eigen::Index n = w.size();
    w = w.cwiseMax(0.0).cwiseMin(1.0);
    Eigen::VectorXd g = s_.Qff * w + c_;
    std::vector<char> held(n);
    double best = std::numeric_limits<double>::infinity();
    int stalled = 0, idle = 0;
    for (; out.passes < maxPasses; ++out.passes) {
      if (cancelled && cancelled()) break;
      out.kkt = residual(w, g);
      if (out.kkt <= tolerance) break;
      // Below a tolerance that rounding cannot reach, the steps still lower f
      // by rounding noise: stop once the residual has not fallen for
      // kIdlePasses passes whose steps lowered f by no more than that
      // (BbwResult::converged then says so). The residual also stays level
      // while a bound set that is too large is given up: Q couples two rings
      // of neighbours, so only its rim's multipliers show the wrong sign and
      // it shrinks by about a ring per pass. Those passes lower f by far more
      // than rounding; kStalledPasses of them without a lower residual end
      // the solve too.
      if (out.kkt < best) {
        best = out.kkt;
        stalled = idle = 0;
      } else {
        const double scale = std::abs(0.5 * w.dot(g + c_));
        if (lastDecrease_ <= kRoundingDecrease * scale) ++idle;
        if (idle >= kIdlePasses || ++stalled >= kStalledPasses) break;
      }
      // The primal-dual prediction of the bound set, moved to its bounds.
      Eigen::VectorXd move = Eigen::VectorXd::Zero(n);
      if (boundsKnown && out.passes == 0) {
        // A coarse solution's bounds: the gradient of its interpolant is
        // noise at the scale of the fine mesh (Q is a fourth-order operator
        // and the interpolant has kinks along every coarse edge), so the
        // prediction from it misses most of the bound set, and the first
        // Newton step then overshoots the bounds over wide areas.
        for (Eigen::Index i = 0; i < n; ++i) held[i] = w[i] == 0 || w[i] == 1;
      } else {
        for (Eigen::Index i = 0; i < n; ++i) {
          const double trial = w[i] - g[i] / s_.diagonal[i];
          held[i] = trial <= 0 || trial >= 1;
          if (held[i]) move[i] = (trial <= 0 ? 0.0 : 1.0) - w[i];
        }
        if (bands_) correctOnRimBand(w, g, tolerance, cancelled, held, move);
      }
      Eigen::VectorXd d = newtonStep(g + s_.Qff * move, held);
      for (Eigen::Index i = 0; i < n; ++i)
        if (held[i]) d[i] = move[i];
      if (lineSearch(w, g, d)) continue;
      // Fallback: the ε-active projected Newton step.
      const double epsilon = std::min(1e-2, out.kkt);
      for (Eigen::Index i = 0; i < n; ++i)
        held[i] = (w[i] <= epsilon && g[i] > 0) || (w[i] >= 1 - epsilon && g[i] < 0);
      d = newtonStep(g, held);
      for (Eigen::Index i = 0; i < n; ++i)
        if (held[i]) d[i] = -g[i] / s_.diagonal[i];
      // No descent left that rounding can resolve: stop, and the residual
      // says how far from the tolerance (BbwResult::converged is false).
      if (!lineSearch(w, g, d)) break;
    }
    out.kkt = residual(w, g);
    return out;
  }

 private:
  /// Replaces the prediction (held, move) on the band around the rims of
  /// the held set by the bound set of the band's own QP, solved to half the
  /// tolerance with the values outside the band fixed at w. No change when
  /// the band would be more than kBandShare of the free vertices at its
  /// narrowest width (then a pass of the whole mesh costs about the same).
  void correctOnRimBand(const Eigen::VectorXd& w, const Eigen::VectorXd& g, double tolerance,
                        const std::function<bool()>& cancelled, std::vector<char>& held,
                        Eigen::VectorXd& move) const {
    const Eigen::Index n = w.size();
    const std::vector<int> band = rimBand(held);
    const int m = static_cast<int>(band.size());
    if (m == 0) return;
    std::vector<int> local(n, -1);
    for (int a = 0; a < m; ++a) local[band[a]] = a;
    System sub;
    std::vector<Eigen::Triplet<double>> entries;
    for (int a = 0; a < m; ++a)
      for (RowMatrix::InnerIterator it(s_.Qff, band[a]); it; ++it)
        if (local[it.col()] >= 0) entries.emplace_back(a, local[it.col()], it.value());
    sub.Qff.resize(m, m);
    sub.Qff.setFromTriplets(entries.begin(), entries.end());
    sub.diagonal = sub.Qff.diagonal();
    sub.QffLower = Eigen::SparseMatrix<double>(sub.Qff).triangularView<Eigen::Lower>();
    Eigen::VectorXd wb(m), gb(m);
    for (int a = 0; a < m; ++a) {
      wb[a] = w[band[a]];
      gb[a] = g[band[a]];
    }
    // The band's linear term holds the fixed values outside it: g − Q_bb w_b.
    const Eigen::VectorXd cb = gb - sub.Qff * wb;
    ActiveSetSolver(sub, cb, false).solve(wb, 0.5 * tolerance, kBandPasses, cancelled, false);
    for (int a = 0; a < m; ++a) {
      const int i = band[a];
      held[i] = wb[a] == 0 || wb[a] == 1;
      move[i] = held[i] ? wb[a] - w[i] : 0.0;
    }
  }

  /// The indices of Q_ff within √#free / kBandHopsPer neighbourhoods (in
  /// Q's graph) of a held vertex that has a free neighbour, widened a
  /// neighbourhood at a time while it stays within kBandShare of the free
  /// vertices; empty when even the rims alone are more than that.
  std::vector<int> rimBand(const std::vector<char>& held) const {
    const Eigen::Index n = static_cast<Eigen::Index>(held.size());
    const long limit = static_cast<long>(kBandShare * static_cast<double>(n));
    std::vector<char> in(n, 0);
    std::vector<int> band, frontier;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!held[i]) continue;
      for (RowMatrix::InnerIterator it(s_.Qff, i); it; ++it)
        if (!held[it.col()]) {
          in[i] = 1;
          frontier.push_back(static_cast<int>(i));
          break;
        }
    }
    if (static_cast<long>(frontier.size()) > limit) return {};
    band = frontier;
    const int hops = std::max(
        1, static_cast<int>(std::lround(std::sqrt(static_cast<double>(n)) / kBandHopsPer)));
    for (int h = 0; h < hops; ++h) {
      std::vector<int> next;
      for (int i : frontier)
        for (RowMatrix::InnerIterator it(s_.Qff, i); it; ++it)
          if (!in[it.col()]) {
            in[it.col()] = 1;
            next.push_back(static_cast<int>(it.col()));
          }
      if (static_cast<long>(band.size() + next.size()) > limit) break;
      band.insert(band.end(), next.begin(), next.end());
      frontier.swap(next);
    }
    std::sort(band.begin(), band.end());
    return band;
  }

  double residual(const Eigen::VectorXd& w, const Eigen::VectorXd& g) const {
    double worst = 0;
    for (Eigen::Index i = 0; i < w.size(); ++i)
      worst = std::max(worst, std::abs(w[i] - std::clamp(w[i] - g[i] / s_.diagonal[i], 0.0, 1.0)));
    return worst;
  }

  /// Projected backtracking along d: the first of 1, ½, ¼, … whose projected
  /// point lowers f is taken. O(nnz(Q)) per trial.
  ///
  /// The decrease is computed from the step s = trial − w itself,
  /// f(w + s) − f(w) = sᵀg + ½ sᵀQs, not as the difference of two values of f:
  /// near the optimum a Newton step lowers f (about 10⁴ on a 25,000-vertex
  /// bar) by less than f's own rounding error, so comparing the two values
  /// rejected good steps depending on the BLAS kernel's rounding, and the
  /// solve stalled at a KKT residual of about 3e-9 on some processors while
  /// it reached 1e-16 on others.
  bool lineSearch(Eigen::VectorXd& w, Eigen::VectorXd& g, const Eigen::VectorXd& d) {
    constexpr int kMaxHalvings = 30;
    double step = 1.0;
    for (int h = 0; h < kMaxHalvings; ++h, step *= 0.5) {
      const Eigen::VectorXd trial = (w + step * d).cwiseMax(0.0).cwiseMin(1.0);
      const Eigen::VectorXd s = trial - w;
      const Eigen::VectorXd Qs = s_.Qff * s;
      const double change = s.dot(g) + 0.5 * s.dot(Qs);
      if (change < 0) {
        lastDecrease_ = -change;
        w = trial;
        g = s_.Qff * w + c_;  // afresh, so that rounding does not accumulate
        return true;
      }
    }
    return false;
  }

  /// Solves Q_FF d_F = −g_F on the vertices F not held (d is 0 on the held).
  /// O(factorization of the free block).
  Eigen::VectorXd newtonStep(const Eigen::VectorXd& g, const std::vector<char>& held) {
    const Eigen::Index n = g.size();
    std::vector<int> local(n, -1);
    int m = 0;
    for (Eigen::Index i = 0; i < n; ++i)
      if (!held[i]) local[i] = m++;
    Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
    if (m == 0) return d;
    std::vector<Eigen::Triplet<double>> entries;
    entries.reserve(static_cast<std::size_t>(s_.QffLower.nonZeros()));
    for (Eigen::Index col = 0; col < n; ++col) {
      if (held[col]) continue;
      for (Eigen::SparseMatrix<double>::InnerIterator it(s_.QffLower, col); it; ++it)
        if (!held[it.row()]) entries.emplace_back(local[it.row()], local[col], it.value());
    }
    Eigen::SparseMatrix<double> block(m, m);
    block.setFromTriplets(entries.begin(), entries.end());
    factor_.compute(block);
    if (factor_.info() != Eigen::Success)
      throw NumericalFailure("the biharmonic system of the free vertices could not be factored");
    Eigen::VectorXd r(m);
    for (Eigen::Index i = 0; i < n; ++i)
      if (!held[i]) r[local[i]] = -g[i];
    const Eigen::VectorXd x = factor_.solve(r);
    for (Eigen::Index i = 0; i < n; ++i)
      if (!held[i]) d[i] = x[local[i]];
    return d;
  }

  /// Passes without a lower KKT residual after which the solve stops: any
  /// kStalledPasses, or kIdlePasses whose step lowered f by at most
  /// kRoundingDecrease × |f|. Late passes on large meshes lower the residual
  /// by only a few percent each, but every one of them does.
  static constexpr int kIdlePasses = 5;
  static constexpr int kStalledPasses = 25;
  static constexpr double kRoundingDecrease = 1e-12;
  /// The rim band's width in neighbourhoods of Q (two rings each) is
  /// √#free / kBandHopsPer, at least one: 2 at 9,850 vertices, 8 at 99,382.
  /// On the bench bar with 4 handles, 99,382 vertices, widths of 2, 3, 4, 6
  /// and 8 took 24–34, 20–29, 17–24, 14–21 and 13–17 passes.
  static constexpr double kBandHopsPer = 40;
  /// The band may cover at most this share of the free vertices. With 16
  /// handles the rims cover much of the mesh, and a fifth made the solve of
  /// 99,382 vertices faster (47 s against 53 s) but that of 4 handles slower.
  static constexpr double kBandShare = 1.0 / 3;
  /// Most passes of a band's own solve.
  static constexpr int kBandPasses = 50;

  const System& s_;
  const Eigen::VectorXd& c_;
  const bool bands_;
  BlockFactor factor_;
  double lastDecrease_ = 0;  // −(f change) of the last step taken
};

/// Largest |wᵢ − clamp(wᵢ − gᵢ/Qᵢᵢ, 0, 1)| over the free vertices.
double kktResidual(const System& s, const Eigen::VectorXd& w, const Eigen::VectorXd& c) {
  const Eigen::VectorXd g = s.Qff * w + c;
  double worst = 0;
  for (Eigen::Index i = 0; i < w.size(); ++i) {
    const double projected = std::clamp(w[i] - g[i] / s.diagonal[i], 0.0, 1.0);
    worst = std::max(worst, std::abs(w[i] - projected));
  }
  return worst;
}

/// Meshes with more free vertices than this start from the QP solutions of a
/// coarser copy (a few times fewer passes on the fine mesh); below it the
/// unconstrained solve is the start.
constexpr int kCoarseStartMinimum = 1200;
/// The coarse copy has this many times fewer vertices. 4 (a chain of levels
/// about twice as coarse each) took 5–20% fewer fine passes than 10 on the
/// bench bars with 4 handles, in about the same time, but left weights 1.2e-3
/// from the QP optimum at 99,382 vertices (midline handles) against 8.3e-4.
constexpr int kCoarsening = 10;
/// The coarse weights only need to find where the bounds hold: they are
/// solved to 1.5 times the fine tolerance, within these limits.
constexpr double kCoarseToleranceMin = 3e-6, kCoarseToleranceMax = 3e-5;

/// The default KKT tolerance: 1e-5 up to kToleranceScaleFrom free vertices,
/// then falling as 1/#free (see BbwOptions::tolerance).
constexpr double kDefaultTolerance = 1e-5;
constexpr double kToleranceScaleFrom = 20000;
double defaultTolerance(int freeVertices) {
  return kDefaultTolerance * std::min(1.0, kToleranceScaleFrom / std::max(1, freeVertices));
}

/// The QP solutions of a decimated copy of the mesh (handle vertices kept),
/// interpolated at the free vertices: #free×#H, or empty when the mesh is
/// too small to be worth it or the copy is not coarser.
Eigen::MatrixXd coarseWarmStart(const Mesh2& mesh, const std::vector<Handle>& handles,
                                const System& s, const BbwOptions& options);

}  // namespace

namespace {

/// Per vertex, the handle it belongs to, or −1.
std::vector<int> handleOwners(const std::vector<Handle>& handles, int nv) {
  std::vector<int> owner(nv, -1);
  for (int j = 0; j < static_cast<int>(handles.size()); ++j)
    for (int v : handles[j].vertices) {
      if (v < 0 || v >= nv)
        throw InvalidInput("handle vertex out of range", "handles/" + std::to_string(j));
      if (owner[v] >= 0)
        throw InvalidInput("handles share a vertex", "handles/" + std::to_string(j));
      owner[v] = j;
    }
  return owner;
}

/// Whether the Laplacian's graph joins each vertex to a handle.
std::vector<char> handledVertices(const Eigen::SparseMatrix<double>& L,
                                  const std::vector<int>& owner) {
  const int nv = static_cast<int>(owner.size());
  std::vector<char> handled(nv, 0);
  std::vector<int> stack;
  for (int v = 0; v < nv; ++v)
    if (owner[v] >= 0) {
      handled[v] = 1;
      stack.push_back(v);
    }
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, v); it; ++it)
      if (!handled[it.row()]) {
        handled[it.row()] = 1;
        stack.push_back(static_cast<int>(it.row()));
      }
  }
  return handled;
}

/// Free: the vertices of handled components that are not handles (and have
/// mass). Fixed: handle vertices, and every vertex of a component without a
/// handle (those keep weight 0 and stay at rest). Q = L M⁻¹ L, split into its
/// free block and the coupling to fixed vertices.
System biharmonicSystem(const Mesh2& mesh, const std::vector<int>& owner) {
  const int nv = mesh.vertexCount();
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(mesh);
  const Eigen::VectorXd mass = lumpedMass(mesh);
  const std::vector<char> handled = handledVertices(L, owner);
  System s;
  s.freeIndex.assign(nv, -1);
  for (int v = 0; v < nv; ++v)
    if (handled[v] && owner[v] < 0 && mass[v] > 0) {
      s.freeIndex[v] = static_cast<int>(s.freeVertex.size());
      s.freeVertex.push_back(v);
    }
  Eigen::VectorXd inverseMass = Eigen::VectorXd::Zero(nv);
  for (int v = 0; v < nv; ++v)
    if (mass[v] > 0) inverseMass[v] = 1.0 / mass[v];
  const Eigen::SparseMatrix<double> Q = L * inverseMass.asDiagonal() * L;
  FixedRowsSplit split = splitFixedRows(Q, s.freeIndex);
  s.Qff = std::move(split.freeBlock);
  s.Qfk = std::move(split.coupling);
  s.diagonal = s.Qff.diagonal();
  s.QffLower = Eigen::SparseMatrix<double>(s.Qff).triangularView<Eigen::Lower>();
  return s;
}

/// What solving every handle's column came to.
struct HandleSolves {
  int passes = 0;
  double worstResidual = 0;
};

/// Solves each handle's column of W (warm starts in, weights out) with the
/// active-set method, in parallel over handles.
HandleSolves solveHandles(const System& s, const Eigen::MatrixXd& C, const BbwOptions& options,
                          bool fromCoarse, Eigen::MatrixXd& W) {
  const int nh = static_cast<int>(C.cols());
#ifdef DEFORM_HAVE_CHOLMOD
  // The handles are solved in parallel, one factorization each: BLAS
  // threads inside each factorization would only compete with them.
  if (openblas_set_num_threads) openblas_set_num_threads(1);
#endif
  // CHOLMOD's supernodal factorization opens OpenMP teams of its own
  // (CHOLMOD_OMP_NUM_THREADS = 4 threads, for loops over single
  // supernodes) unless it runs inside an active parallel region; on two
  // cores those teams made each factorization about 4× slower. So the
  // handles always run in a team of at least two threads, of which
  // `workers` take handles: with one worker the second thread leaves at
  // once, and CHOLMOD's teams are still nested, hence serial.
  const int workers = std::max(1, options.threads > 0 ? options.threads : omp_get_max_threads());
  std::atomic<int> next{0}, steps{0};
  int done = 0;  // guarded by progressMutex
  std::mutex progressMutex;
  std::exception_ptr failure;  // an exception may not leave the parallel region
  std::vector<double> residuals(nh, 0.0);
  const auto solveHandle = [&](int j) {
    Eigen::VectorXd w = W.col(j);
    const Eigen::VectorXd c = C.col(j);
    const auto outcome =
        ActiveSetSolver(s, c).solve(w, options.tolerance, options.maxIterations, options.cancelled,
                                    fromCoarse);
    steps += outcome.passes;
    residuals[j] = kktResidual(s, w, c);
    W.col(j) = w;
    // Counted under the lock: counted outside it, a thread could report
    // its count after another thread's larger one (0.55 after 1.0).
    std::lock_guard lock(progressMutex);
    const int finished = ++done;
    if (options.progress) options.progress(0.1 + 0.9 * finished / nh);
  };
  // Largest supports first (their blocks are the costliest to factor), so
  // that no thread is left with a large handle after the others finish.
  std::vector<int> order(nh);
  std::vector<long> support(nh);
  for (int j = 0; j < nh; ++j) {
    order[j] = j;
    support[j] = (W.col(j).array() > 0).count();
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return support[a] > support[b]; });
#pragma omp parallel num_threads(std::max(2, workers))
  if (omp_get_thread_num() < workers) {
    for (int k = next++; k < nh; k = next++) {
      try {
        solveHandle(order[k]);
      } catch (...) {
        std::lock_guard lock(progressMutex);
        if (!failure) failure = std::current_exception();
      }
    }
  }
  if (failure) std::rethrow_exception(failure);
  if (options.cancelled && options.cancelled()) throw Cancelled();
  return {steps.load(), *std::max_element(residuals.begin(), residuals.end())};
}

/// The per-handle QPs solved, before normalisation: #V×#H weights (rows of
/// handle vertices exact, rows of unhandled components 0), with what the
/// solves came to and the tolerance they used.
struct QpSolution {
  Eigen::MatrixXd weights;
  HandleSolves solves;
  double tolerance = 0;
};

QpSolution solveQps(const Mesh2& mesh, const std::vector<Handle>& handles,
                    const BbwOptions& requested) {
  BbwOptions options = requested;
  const int nv = mesh.vertexCount(), nh = static_cast<int>(handles.size());
  if (nh == 0) throw InvalidInput("at least one handle is needed", "handles");
  const std::vector<int> owner = handleOwners(handles, nv);
  const System s = biharmonicSystem(mesh, owner);
  const int nf = static_cast<int>(s.freeVertex.size());
  if (!(options.tolerance > 0)) options.tolerance = defaultTolerance(nf);

  QpSolution qp;
  qp.tolerance = options.tolerance;
  qp.weights = Eigen::MatrixXd::Zero(nv, nh);
  for (int v = 0; v < nv; ++v)
    if (owner[v] >= 0) qp.weights(v, owner[v]) = 1.0;
  if (nf == 0) return qp;
  // c_j = Q_fk w_k for handle j's boundary values; the warm starts are the
  // QP solutions of a coarser copy, or the unconstrained solutions.
  Eigen::MatrixXd C(nf, nh);
  for (int j = 0; j < nh; ++j) C.col(j) = s.Qfk * qp.weights.col(j);
  Eigen::MatrixXd W = coarseWarmStart(mesh, handles, s, options);
  const bool fromCoarse = W.size() != 0;
  if (!fromCoarse) W = SpdSolver(Eigen::SparseMatrix<double>(s.Qff)).solve(-C);
  if (options.progress) options.progress(0.1);
  qp.solves = solveHandles(s, C, options, fromCoarse, W);
  for (int f = 0; f < nf; ++f) qp.weights.row(s.freeVertex[f]) = W.row(f);
  return qp;
}

}  // namespace

BbwResult boundedBiharmonicWeights(const Mesh2& mesh, const std::vector<Handle>& handles,
                                   const BbwOptions& options) {
  const auto start = Clock::now();
  QpSolution qp = solveQps(mesh, handles, options);
  BbwResult result;
  result.tolerance = qp.tolerance;
  result.kktResidual = qp.solves.worstResidual;
  result.converged = qp.solves.worstResidual <= qp.tolerance;
  result.iterations = qp.solves.passes;
  result.weights = std::move(qp.weights);
  // Partition of unity: each handled row is divided by its sum.
  for (int v = 0; v < result.weights.rows(); ++v) {
    const double sum = result.weights.row(v).sum();
    if (sum > 0) result.weights.row(v) /= sum;
  }
  result.milliseconds = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return result;
}

namespace {

Eigen::MatrixXd coarseWarmStart(const Mesh2& mesh, const std::vector<Handle>& handles,
                                const System& s, const BbwOptions& options) {
  const int nf = static_cast<int>(s.freeVertex.size());
  if (nf < kCoarseStartMinimum) return {};
  std::vector<int> locked;
  for (const Handle& h : handles) locked.insert(locked.end(), h.vertices.begin(), h.vertices.end());
  CoarseMesh coarse = decimate(mesh, locked, mesh.vertexCount() / kCoarsening);
  if (coarse.mesh.vertexCount() * 2 > mesh.vertexCount()) return {};
  // Edge collapses leave obtuse angles, and where the two opposite an edge
  // sum to more than π its cotangent weight is negative: the coarse QPs
  // then put many small islands of vertices at 0 that the fine mesh does
  // not have, and the fine passes are spent removing them. After the
  // flips no interior edge is left with a negative weight.
  flipToDelaunay(coarse.mesh);
  std::vector<int> coarseOf(mesh.vertexCount(), -1);
  for (int c = 0; c < coarse.mesh.vertexCount(); ++c) coarseOf[coarse.fineVertex[c]] = c;
  std::vector<Handle> coarseHandles = handles;
  for (Handle& h : coarseHandles)
    for (int& v : h.vertices) {
      v = coarseOf[v];
      if (v < 0) return {};  // a handle vertex did not survive: start from scratch
    }
  BbwOptions coarseOptions;
  coarseOptions.tolerance =
      std::clamp(1.5 * options.tolerance, kCoarseToleranceMin, kCoarseToleranceMax);
  coarseOptions.maxIterations = options.maxIterations;
  coarseOptions.cancelled = options.cancelled;
  coarseOptions.threads = options.threads;
  // The coarse QP solutions themselves, not the normalised weights: where a
  // weight is held at 1 the other handles' weights need not be 0, and
  // dividing by the row sum would move it off the bound.
  const Eigen::MatrixXd coarseWeights = solveQps(coarse.mesh, coarseHandles, coarseOptions).weights;
  const PointLocator locator(coarse.mesh);
  Eigen::MatrixXd W(nf, static_cast<Eigen::Index>(handles.size()));
  for (int f = 0; f < nf; ++f) {
    const int v = s.freeVertex[f];
    const MeshLocation where = locator.locate(mesh.vertices.row(v).transpose());
    Eigen::Vector3d b = where.barycentric.cwiseMax(0.0);
    b /= b.sum();
    W.row(f).setZero();
    for (int k = 0; k < 3; ++k)
      W.row(f) += b[k] * coarseWeights.row(coarse.mesh.triangles(where.triangle, k));
  }
  return W;
}

}  // namespace

}  // namespace deform

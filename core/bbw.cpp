#include "core/bbw.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <string>

#include "core/cotangent.h"
#include "core/errors.h"
#include "core/spd_solver.h"

namespace deform {
namespace {

using Clock = std::chrono::steady_clock;
using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// The shared part of all handles' QPs: Q restricted to the free vertices,
/// factored once, and its coupling to the fixed ones.
struct System {
  std::vector<int> freeVertex;  // free index → vertex
  std::vector<int> freeIndex;   // vertex → free index or −1
  RowMatrix Qff;                // symmetric, both triangles
  RowMatrix Qfk;                // free rows × all columns (free columns zero)
  Eigen::VectorXd diagonal;     // Q_ii over the free vertices
  std::unique_ptr<SpdSolver> solver;
};

/// Projected Newton solution [Bertsekas 1982] of one handle's box-constrained QP
///   min f(w) = ½ wᵀ Q_ff w + cᵀ w  subject to 0 ≤ w ≤ 1.
/// Each pass splits the vertices into those held at a bound (within ε of it,
/// with the gradient pushing outward) and the rest; the Newton direction on
/// the rest comes from conjugate gradients preconditioned with the shared
/// factorization of Q_ff (so nothing is refactored), solved inexactly at
/// first and more tightly as the KKT residual falls; the held ones take a
/// diagonally scaled gradient step; a projected backtracking search keeps f
/// decreasing. Many constraints may change per pass, and unlike a plain
/// primal-dual active-set iteration it cannot cycle on this non-M-matrix.
class ProjectedNewton {
 public:
  ProjectedNewton(const System& system, const Eigen::VectorXd& c) : s_(system), c_(c) {}

  struct Outcome {
    int passes = 0, steps = 0;
    double kkt = 0;
  };

  Outcome solve(Eigen::VectorXd& w, double tolerance, int maxSteps,
                const std::function<bool()>& cancelled) const {
    Outcome out;
    const Eigen::Index n = w.size();
    w = w.cwiseMax(0.0).cwiseMin(1.0);
    Eigen::VectorXd g = s_.Qff * w + c_;
    double f = objective(w, g);
    constexpr int kMaxPasses = 500;
    constexpr int kMaxHalvings = 30;
    std::vector<char> held(n);
    for (; out.passes < kMaxPasses && out.steps < maxSteps; ++out.passes) {
      if (cancelled && cancelled()) break;
      out.kkt = residual(w, g);
      if (out.kkt <= tolerance) break;
      const double epsilon = std::min(1e-2, out.kkt);
      for (Eigen::Index i = 0; i < n; ++i)
        held[i] = (w[i] <= epsilon && g[i] > 0) || (w[i] >= 1 - epsilon && g[i] < 0);
      Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
      // Inexact Newton: the CG tolerance tightens with the residual.
      const double cgTolerance = std::clamp(std::sqrt(out.kkt), 1e-10, 0.5);
      out.steps += conjugateGradients(g, held, d, cgTolerance, maxSteps - out.steps);
      for (Eigen::Index i = 0; i < n; ++i)
        if (held[i]) d[i] = -g[i] / s_.diagonal[i];
      double step = 1.0;
      bool improved = false;
      for (int h = 0; h < kMaxHalvings; ++h, step *= 0.5) {
        const Eigen::VectorXd trial = (w + step * d).cwiseMax(0.0).cwiseMin(1.0);
        const Eigen::VectorXd trialG = s_.Qff * trial + c_;
        const double trialF = objective(trial, trialG);
        if (trialF < f) {
          w = trial;
          g = trialG;
          f = trialF;
          improved = true;
          break;
        }
      }
      if (!improved) break;  // at the optimum to rounding
    }
    out.kkt = residual(w, g);
    return out;
  }

 private:
  double objective(const Eigen::VectorXd& w, const Eigen::VectorXd& g) const {
    return 0.5 * w.dot(g + c_);  // ½ wᵀQw + cᵀw with g = Qw + c
  }

  double residual(const Eigen::VectorXd& w, const Eigen::VectorXd& g) const {
    double worst = 0;
    for (Eigen::Index i = 0; i < w.size(); ++i)
      worst = std::max(worst, std::abs(w[i] - std::clamp(w[i] - g[i] / s_.diagonal[i], 0.0, 1.0)));
    return worst;
  }

  /// Approximately solves Q_FF d_F = −g_F on the vertices not held (F).
  int conjugateGradients(const Eigen::VectorXd& g, const std::vector<char>& held, Eigen::VectorXd& d,
                         double relativeTolerance, int maxSteps) const {
    const Eigen::Index n = g.size();
    const auto restrict = [&](Eigen::VectorXd& v) {
      for (Eigen::Index i = 0; i < n; ++i)
        if (held[i]) v[i] = 0;
    };
    Eigen::VectorXd r = -g;
    restrict(r);
    const double r0 = r.norm();
    if (!(r0 > 0)) return 0;
    Eigen::VectorXd z = s_.solver->solve(r);
    restrict(z);
    Eigen::VectorXd p = z, q(n);
    double rz = r.dot(z);
    int step = 0;
    while (step < maxSteps) {
      q = s_.Qff * p;
      restrict(q);
      const double pq = p.dot(q);
      if (!(pq > 0)) break;
      const double alpha = rz / pq;
      d += alpha * p;
      r -= alpha * q;
      ++step;
      if (r.norm() <= relativeTolerance * r0) break;
      z = s_.solver->solve(r);
      restrict(z);
      const double rzNext = r.dot(z);
      p = z + (rzNext / rz) * p;
      rz = rzNext;
    }
    return step;
  }

  const System& s_;
  const Eigen::VectorXd& c_;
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

}  // namespace

BbwResult boundedBiharmonicWeights(const Mesh2& mesh, const std::vector<Handle>& handles,
                                   const BbwOptions& options) {
  const auto start = Clock::now();
  const int nv = mesh.vertexCount(), nh = static_cast<int>(handles.size());
  if (nh == 0) throw InvalidInput("at least one handle is needed", "handles");

  // Fixed: handle vertices, and every vertex of a component without a handle
  // (those keep weight 0 and stay at rest).
  std::vector<int> owner(nv, -1);
  for (int j = 0; j < nh; ++j)
    for (int v : handles[j].vertices) {
      if (v < 0 || v >= nv) throw InvalidInput("handle vertex out of range", "handles/" + std::to_string(j));
      if (owner[v] >= 0) throw InvalidInput("handles share a vertex", "handles/" + std::to_string(j));
      owner[v] = j;
    }
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(mesh);
  const Eigen::VectorXd mass = lumpedMass(mesh);
  // A vertex is in a handled component when the Laplacian's graph joins it to a handle.
  std::vector<char> handled(nv, 0);
  {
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
  }
  System s;
  s.freeIndex.assign(nv, -1);
  for (int v = 0; v < nv; ++v)
    if (handled[v] && owner[v] < 0 && mass[v] > 0) {
      s.freeIndex[v] = static_cast<int>(s.freeVertex.size());
      s.freeVertex.push_back(v);
    }
  const int nf = static_cast<int>(s.freeVertex.size());

  // Q = L M⁻¹ L, split into its free block and the coupling to fixed vertices.
  Eigen::VectorXd inverseMass = Eigen::VectorXd::Zero(nv);
  for (int v = 0; v < nv; ++v)
    if (mass[v] > 0) inverseMass[v] = 1.0 / mass[v];
  const Eigen::SparseMatrix<double> Q = L * inverseMass.asDiagonal() * L;
  {
    std::vector<Eigen::Triplet<double>> ff, fk;
    for (int col = 0; col < Q.outerSize(); ++col)
      for (Eigen::SparseMatrix<double>::InnerIterator it(Q, col); it; ++it) {
        const int fi = s.freeIndex[it.row()];
        if (fi < 0) continue;
        const int fj = s.freeIndex[col];
        if (fj >= 0)
          ff.emplace_back(fi, fj, it.value());
        else
          fk.emplace_back(fi, col, it.value());
      }
    s.Qff.resize(nf, nf);
    s.Qff.setFromTriplets(ff.begin(), ff.end());
    s.Qfk.resize(nf, nv);
    s.Qfk.setFromTriplets(fk.begin(), fk.end());
  }
  s.diagonal = s.Qff.diagonal();
  BbwResult result;
  result.weights = Eigen::MatrixXd::Zero(nv, nh);
  for (int v = 0; v < nv; ++v)
    if (owner[v] >= 0) result.weights(v, owner[v]) = 1.0;

  if (nf > 0) {
    s.solver = std::make_unique<SpdSolver>(Eigen::SparseMatrix<double>(s.Qff));
    // c_j = Q_fk w_k for handle j's boundary values; the unconstrained
    // solutions are the warm starts.
    Eigen::MatrixXd C(nf, nh);
    for (int j = 0; j < nh; ++j) C.col(j) = s.Qfk * result.weights.col(j);
    Eigen::MatrixXd W = s.solver->solve(-C);
    if (options.progress) options.progress(0.1);

    std::atomic<int> done{0}, steps{0};
    std::mutex progressMutex;
    double worst = 0;
#pragma omp parallel for schedule(dynamic, 1) reduction(max : worst)
    for (int j = 0; j < nh; ++j) {
      Eigen::VectorXd w = W.col(j);
      const Eigen::VectorXd c = C.col(j);
      const auto outcome = ProjectedNewton(s, c).solve(w, options.tolerance, options.maxIterations, options.cancelled);
      steps += outcome.steps;
      worst = std::max(worst, kktResidual(s, w, c));
      W.col(j) = w;
      const int finished = ++done;
      if (options.progress) {
        std::lock_guard lock(progressMutex);
        options.progress(0.1 + 0.9 * finished / nh);
      }
    }
    if (options.cancelled && options.cancelled()) throw Cancelled();
    result.kktResidual = worst;
    result.converged = worst <= options.tolerance;
    result.iterations = steps;
    for (int f = 0; f < nf; ++f) result.weights.row(s.freeVertex[f]) = W.row(f);
  }
  // Partition of unity: each handled row is divided by its sum.
  for (int v = 0; v < nv; ++v) {
    const double sum = result.weights.row(v).sum();
    if (sum > 0) result.weights.row(v) /= sum;
  }
  result.milliseconds = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return result;
}

}  // namespace deform

#pragma once
/// Bounded biharmonic weights [Jacobson, Baran, Popović & Sorkine 2011].
///
/// For each handle j, minimise ½ wⱼᵀ Q wⱼ with Q = L M⁻¹ L (cotangent
/// Laplacian L, lumped mass M) subject to wⱼ = 1 on handle j's vertices,
/// wⱼ = 0 on every other handle's vertices and 0 ≤ wⱼ ≤ 1; then rows are
/// normalised to sum to one (the per-handle QPs are independent, so they run
/// in parallel, and their sums are already close to one).
///
/// Each QP is solved by a primal-dual active-set iteration with a line-search
/// safeguard: a pass predicts which vertices sit at a bound and solves the
/// others' Newton system exactly, factoring their block of Q (CHOLMOD's
/// supernodal Cholesky when SuiteSparse is there). Meshes with more than
/// 1,200 free vertices start from the QP solutions of a copy decimated to
/// a tenth of the vertices (itself started from a coarser one, and so on),
/// and their first pass holds the vertices that those put exactly at a bound.
/// The copy's edges are flipped to its Delaunay triangulation first: edge
/// collapses leave edges whose opposite angles sum to more than π, their
/// cotangent weights are negative, and the coarse QPs then held small
/// islands of vertices at 0 that the fine solution does not have (16 handles
/// on the 99,382-vertex bench bar: up to 18 separate zero sets per handle on
/// its 9,922-vertex copy, at most 6 after the flips, 1–4 on the fine mesh).
/// The flips halved the fine passes there: 4 handles 17–23 → 11–12, 16
/// handles 127–180 → 55–74.
///
/// After the first pass, each pass corrects its prediction on a band around
/// the rims of the bound set (the free vertices within a few neighbourhoods
/// of Q of a held vertex next to a free one, at most a third of them): the
/// QP on the band, with the values outside it fixed, is solved by the same
/// method, and its bound set replaces the prediction there. Without it a
/// rim moves by about a ring per pass (Q couples two rings of neighbours, so
/// inside a held region the multipliers are zero and only the rim's show
/// the wrong sign); on the bench bar with 4 handles it cut the passes from
/// 19–43 to 10–18 at 9,850 vertices and from 74–93 to 17–23 at 99,382.
///
/// Why the start is the coarse QP solutions and not the coarse weights: the
/// weights are normalised, and where a handle's weight is held at 1 the
/// others' need not be 0, so the normalised weight lies below the bound. With
/// handles at uneven gaps (the bench bar with handles at x = 0.05, 1, 2, 3.95)
/// that moved the start off the bound over wide areas; the first fine pass
/// then overshot 1 there, held hundreds of vertices too many at 1, and gave
/// them up about a ring per pass (Q couples two rings of neighbours, so only
/// the rim of a bound set that is too large shows multipliers of the wrong
/// sign). At 9,850 vertices the hard and random placements took 37 and 63
/// passes and stopped with KKT residuals 10 and 44 times the tolerance; they
/// now meet it in 22 and 43 (the even midline placement: 20 before, 19 now).
///
/// Why each pass factors its own block rather than reusing one factor (the
/// figures are from the 99,382-vertex bench bar, 4 handles, 2 cores):
/// - one factor of the whole free block, shared by handles and passes, only
///   serves as a preconditioner for the smaller Newton systems, and CG then
///   needs hundreds of steps per pass (9,850 vertices: 5.1 s against 0.23 s);
/// - updating the previous pass's factor (CHOLMOD's row additions and
///   deletions) costs 1.4–2 ms per vertex that joins or leaves the bound set,
///   and 500–8,000 do per pass, against about 0.25 s for a new factor;
/// - sharing the fill-reducing ordering alone saves nothing: the analysis is
///   under a fifth of a pass, and the whole block's ordering restricted to a
///   pass's block gives 3–5% more fill and 10–16% more flops.

#include <Eigen/Core>
#include <functional>
#include <stdexcept>

#include "core/mesh/mesh.h"
#include "core/skinning/handles.h"

namespace deform {

struct BbwOptions {
  /// Stop when the KKT residual (see BbwResult) is below this, in weight
  /// units. 0 (the default) takes 1e-5 on meshes of up to 20,000 free
  /// vertices and 1e-5 × 20,000 / #free above: the residual is measured per
  /// vertex, and the weight error it leaves grows with the mesh (on the bench
  /// bar with 4 handles, 1e-5 left weights up to 3e-4 from the QP optimum at
  /// 9,850 vertices but 4e-3 at 99,382, where 2e-6 leaves under 1e-3).
  double tolerance = 0;
  /// Most passes (one factorization each) of each handle's QP.
  int maxIterations = 200;
  /// Threads that solve handles side by side; 0 takes OpenMP's default
  /// (OMP_NUM_THREADS, else one per core).
  int threads = 0;
  /// Called now and then with the fraction done, in [0, 1]; may be empty.
  std::function<void(double)> progress;
  /// Polled between solver passes; when it returns true the computation
  /// stops early and boundedBiharmonicWeights throws Cancelled. May be empty.
  std::function<bool()> cancelled;
};

/// Thrown when BbwOptions::cancelled asked to stop.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("the weight computation was cancelled") {}
};

struct BbwResult {
  /// #V×#H weights in [0, 1], rows summing to 1 (rows of vertices in a
  /// component without handles are all 0: those vertices stay at rest).
  Eigen::MatrixXd weights;
  /// Largest KKT violation of the per-handle QPs before normalisation, in
  /// weight units: max over vertices and handles of
  /// |wᵢ − clamp(wᵢ − gᵢ / Qᵢᵢ, 0, 1)| with g = Q w the gradient.
  double kktResidual = 0;
  /// Passes of the QP solver, summed over the handles (the coarse start's
  /// not counted).
  int iterations = 0;
  /// The KKT tolerance the solve used (BbwOptions::tolerance, or the one
  /// chosen for the mesh).
  double tolerance = 0;
  /// Whether every handle's QP met the tolerance within the iteration limit.
  bool converged = true;
  double milliseconds = 0;
};

/// Computes bounded biharmonic weights.
/// @param mesh     validated mesh (#V vertices)
/// @param handles  #H ≥ 1 resolved handles (disjoint vertex sets)
/// @throws InvalidInput ("handles": none, or overlapping)
/// @throws NumericalFailure if the system cannot be factored
BbwResult boundedBiharmonicWeights(const Mesh2& mesh, const std::vector<Handle>& handles,
                                   const BbwOptions& options = {});

}  // namespace deform

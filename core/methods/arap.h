#pragma once
/// As-rigid-as-possible manipulation of planar meshes
/// [Igarashi, Moscovich & Hughes 2005; Sorkine & Alexa 2007].
///
/// Minimises, over deformed positions U (#V×2) and per-cell rotations R,
///
///   elements: E(U) = Σ_t Σ_{e∈t} ½ cot θ_e ‖u_e − R_t v_e‖²
///   spokes:   E(U) = Σ_i Σ_{j∈N(i)} w_ij ‖u_ij − R_i v_ij‖²,  w_ij = ½(cot α_ij + cot β_ij)
///
/// where v_e / u_e are an edge's rest / deformed vectors and θ_e is the rest
/// angle opposite e, subject to U(pins) = targets. Local step: the closed-form
/// 2-D rotation that best fits each cell. Global step: one solve with the
/// cotangent Laplacian restricted to the free vertices, factored once in the
/// constructor, for both coordinates at once.
///
/// Pins hold vertices, or points inside triangles: a point pin is the linear
/// constraint that its barycentric combination of the triangle's corners
/// reaches the target, kept exactly next to the prefactored system
/// (point_constraints.h). A pin may also turn: the cells about it then keep
/// the pin's rotation instead of their best fit, as a puppet tool's turned
/// pin does, and the rest bends as rigidly as it can around them.
///
/// Components are treated separately: one with no pin stays at rest, one with
/// a single pin translates with it (turned about it, if the pin turns), the
/// others are solved.

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/methods/pin_deformer.h"
#include "core/numeric/spd_solver.h"

namespace deform {

enum class ArapEnergy { Elements, Spokes };
enum class ArapAcceleration { None, Anderson, Lbfgs };

/// Options of one solve.
struct ArapSolveOptions {
  ArapEnergy energy = ArapEnergy::Elements;
  /// Maximum number of local/global iterations (global solves), ≥ 0.
  int maxIterations = 10;
  /// Stop when the relative energy decrease (E_{k-1} − E_k) / E_{k-1} of an
  /// iteration falls below this. The default suits interactive drags: from
  /// the multi-level start of a warm solve one iteration usually meets it,
  /// leaving the energy well under 1% above its converged value
  /// (docs/benchmarks.md, "Drags").
  double tolerance = 1e-3;
  /// How the local/global fixed-point iteration is sped up; every variant
  /// keeps the energy monotone:
  /// - None: plain alternation of local and global steps.
  /// - Anderson: Anderson acceleration of the iteration [Peng et al. 2018],
  ///   falling back to the plain step when the mixed point would raise the energy.
  /// - Lbfgs (default): L-BFGS on E(x) = min_R E(x, R) with the prefactored
  ///   Laplacian as initial Hessian [Liu et al. 2017], so that with no history
  ///   its step is exactly the local/global step; Armijo backtracking, and the
  ///   plain step as fall-back. Measured fastest on the bench bars.
  ArapAcceleration acceleration = ArapAcceleration::Lbfgs;
  /// Number of previous iterates used by Anderson or L-BFGS.
  int history = 5;
  /// With a warm start on a mesh that has coarse levels (2,000 free vertices
  /// or more), start from the warm start moved by a multi-level coarse-grid
  /// correction towards the new targets (the full approximation scheme: each
  /// coarse level minimises its energy less a linear term that makes it agree
  /// with the finer level at the warm start, so its own discretisation error
  /// does not enter). One or two fine iterations then bring a drag's answer
  /// near converged, where plain warm iterations need tens. Off: the fine
  /// iterations start from the warm start itself.
  bool coarseWarmStart = true;
  /// Turning pins: empty, or one angle per pin in radians (counter-clockwise
  /// in a y-up frame; NaN for a pin that does not turn). The cells about a
  /// turning pin (pinning::turnRegions: within kTurnRadius of the rest
  /// mesh's bounding diagonal, and at most half way to the nearest other
  /// pin; always the cells that hold it) keep its rotation.
  std::vector<double> pinAngles;
};

/// How far about a turning pin the cells keep its rotation at most, as a
/// fraction of the rest mesh's bounding diagonal.
constexpr double kTurnRadius = 0.1;

/// Wall time spent in the parts of a solve, in milliseconds.
struct ArapTiming {
  /// Choosing the starting pose: a cold start's candidates, or a warm
  /// start's multi-level correction and its rigid competitor.
  double initialGuess = 0;
  double local = 0;
  double global = 0;
  double total = 0;
};

/// What a solve leaves for a later warm start from its answer (opaque): the
/// energy gradient at the answer for the targets it was solved for, which
/// the next solve's multi-level start would otherwise compute again.
struct ArapWarmState;

struct ArapResult {
  /// #V×2 deformed positions; pins sit exactly on their targets.
  Eigen::MatrixX2d vertices;
  /// Energy after each iteration (best-fit rotations for that iteration's
  /// positions); energy.size() == iterations. Non-increasing.
  std::vector<double> energy;
  /// Energy of the starting pose (before the first iteration).
  double initialEnergy = 0;
  int iterations = 0;
  /// True when the tolerance was met before maxIterations.
  bool converged = false;
  /// Relative energy decrease (E_{k-1} − E_k) / E_{k-1} of the last
  /// iteration: how far from converged the answer still is (the energy above
  /// the converged one is, for these linearly converging iterations, a small
  /// multiple of this). 0 when the pose is rigid or the last step could no
  /// longer lower the energy; NaN when no iteration ran on a pose not known
  /// to be converged.
  double relativeChange = NAN;
  /// Accelerated trial points that were rejected (Anderson: for the plain
  /// step; L-BFGS: line-search halvings).
  int rejectedAccelerations = 0;
  ArapTiming timing;
  /// For the next solve from `vertices` (see solve's `warmState`); null
  /// unless the L-BFGS iteration ran.
  std::shared_ptr<const ArapWarmState> warmState;
};

/// The lowest curvature of the elements energy at a pose, relative to the
/// global step's metric: the smallest λ with H d = λ·2L d over the free
/// positions that keep the pins (H the Hessian of E(x) = min_R E(x, R), L
/// the prefactored Laplacian). 2L is H with the rotations held, so λ ≤ 1;
/// λ > 0 where the pose is a strict local minimum of the energy, once it is
/// converged, and λ < 0 where some small change of it lowers the energy at
/// second order: a shape that is about to snap to another one.
struct ArapCurvature {
  /// The smallest Ritz value found (an upper bound of the true smallest λ,
  /// close to it once `residual` is small); NaN with no free vertex.
  double lowest = NAN;
  /// #V×2 direction of that curvature, zero on the known rows, scaled to a
  /// largest row norm of 1 (its sign is arbitrary).
  Eigen::MatrixX2d direction;
  /// ‖K d − λ d‖ in the metric, for K = (2L)⁻¹H and d of unit metric norm.
  double residual = NAN;
  /// Lanczos steps taken.
  int steps = 0;
};

/// Wall time of the phases of ArapDeformer's precomputation (what setting a
/// pin set costs), ms; the phases add up to `total` but for a few µs.
struct PrecomputeTimings {
  /// validateMesh on the rest mesh (0 when given its report).
  double validation = 0;
  /// Checking the pins, each vertex's role, the pins and free vertices per component.
  double pinRoles = 0;
  /// The half-cotangents of every triangle. (The per-element cells and
  /// corner vectors are built after the factorization, or beside it on
  /// large meshes: cellsWait.)
  double cells = 0;
  /// Assembling the cotangent Laplacian. (The spokes energy's weights, its
  /// off-diagonal, are extracted on the first spokes-energy solve.)
  double laplacian = 0;
  /// Splitting the Laplacian into L_ff and L_fk.
  double split = 0;
  /// Factoring L_ff, phase by phase.
  SpdTimings factor;
  /// Groups of mesh-adjacent pins (cold-start candidates).
  double pinGroups = 0;
  /// Building the per-element cells and corner vectors, or on large meshes
  /// waiting for them, built on another thread from the Laplacian's
  /// assembly on.
  double cellsWait = 0;
  /// Waiting, after the above, for the coarse levels of the multi-level
  /// solve (a decimated copy and its own deformer), built on another thread
  /// from the start of the factorization; 0 on meshes without them.
  double coarseWait = 0;
  double total = 0;
};

class Stopwatch;

/// Precomputation for one mesh and one pin set; immutable, so `solve` may be
/// called from several threads at once. (Meshes with 2,000 free vertices or
/// more get coarse levels for the multi-level solve, built in the
/// constructor; the spokes energy's weights are built on their first use,
/// behind std::call_once.)
class ArapDeformer final : public PinDeformer {
 public:
  /// Validates the mesh, builds cotangent weights and factors the free block.
  /// O(factorization); precomputeTimings() tells the phases apart.
  /// @param rest  rest mesh (validated again here; a clockwise one is flipped)
  /// @param pins  #P distinct pins held at their targets (resolvePins)
  /// @throws InvalidInput on an invalid mesh ("triangles/t", ...) or pins
  ///         ("i": out of range, repeated, a point the other pins already
  ///         hold, more than 128 points)
  /// @throws NumericalFailure if the factorization fails
  ArapDeformer(Mesh2 rest, std::vector<MeshPin> pins);
  /// Vertex pins: #P distinct vertex indices.
  ArapDeformer(Mesh2 rest, const std::vector<int>& pins) : ArapDeformer(std::move(rest), vertexPins(pins)) {}
  /// The same for a mesh validated already (a session's, validated at
  /// upload), without validating it again: about 4% of the precomputation.
  /// @param rest    a mesh validateMesh accepted (and oriented)
  /// @param report  what validateMesh(rest) returned
  /// @throws InvalidInput on pins as above, or a report of another size
  ArapDeformer(Mesh2 rest, const MeshReport& report, std::vector<MeshPin> pins);
  ArapDeformer(Mesh2 rest, const MeshReport& report, const std::vector<int>& pins)
      : ArapDeformer(std::move(rest), report, vertexPins(pins)) {}
  ~ArapDeformer();
  ArapDeformer(const ArapDeformer&) = delete;
  ArapDeformer& operator=(const ArapDeformer&) = delete;

  /// Deforms the mesh so the pins reach their targets.
  /// @param targets    #P×2 target positions, in pin order
  /// @param options    iteration limits, energy, acceleration
  /// @param warmStart  #V×2 starting pose (e.g. the previous result), unless
  ///                   the rest pose moved by the pins' best rigid fit has a
  ///                   lower energy (so pins sent back to rest, or moved
  ///                   rigidly, give that pose exactly; with point or turning
  ///                   pins and a fitting `warmState`, that pose is tried
  ///                   only when the pins moved rigidly); ignored when its
  ///                   energy overflows; when null, the lowest-energy of a few cheap candidates:
  ///                   the rest pose moved by the rigid motion that best fits
  ///                   the pins, and one global step per large group of
  ///                   adjacent pins with every cell turned like that group
  /// @param warmState  with a warm start that is an earlier answer of this
  ///                   deformer, that answer's ArapResult::warmState (or
  ///                   null): saves recomputing its gradient. Ignored when it
  ///                   comes from another deformer, or from a solve with
  ///                   another energy or other pin angles.
  /// @throws InvalidInput ("targets", "targets/i": wrong size or not finite;
  ///         "targets/i/angle": not finite; "warmStart": wrong size or not finite)
  ArapResult solve(const Eigen::MatrixX2d& targets, const ArapSolveOptions& options,
                   const Eigen::MatrixX2d* warmStart = nullptr,
                   const ArapWarmState* warmState = nullptr) const;

  /// PinDeformer's verb: `solve(targets, {}, nullptr).vertices`, a cold
  /// start with the default options.
  Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const override;
  /// With turning pins: a cold start with the default options and these angles.
  Eigen::MatrixX2d solveTurning(const Eigen::MatrixX2d& targets,
                                const std::vector<double>& angles) const override;

  /// The energy of a pose with its best-fit rotations (the turning pins'
  /// cells with theirs, given `pinAngles` as in ArapSolveOptions).
  double energy(const Eigen::MatrixX2d& pose, ArapEnergy energy = ArapEnergy::Elements,
                const std::vector<double>& pinAngles = {}) const;

  /// The lowest curvature of the elements energy at `pose` (ArapCurvature),
  /// by `steps` Lanczos steps on (2L)⁻¹H with the prefactored solver and
  /// exact Hessian products (the turning pins' cells, which keep their
  /// rotation, add only their 2L part). Costs `steps` back-substitutions and
  /// keeps `steps` vectors of #free×2: an analysis of an answer (is it
  /// stable?), not part of a solve.
  /// @throws InvalidInput ("pose": wrong size or not finite; "steps": < 1)
  ArapCurvature lowestCurvature(const Eigen::MatrixX2d& pose, int steps = 40,
                                const std::vector<double>& pinAngles = {}) const;
  const Mesh2& rest() const { return rest_; }
  const std::vector<MeshPin>& pins() const { return pins_; }
  /// Number of vertices solved for (not pinned, not held by a component rule).
  int freeCount() const;
  /// Name of the sparse factorization in use (e.g. "cholmod-ordering+ldlt").
  std::string solverName() const;
  /// Number of coarse levels under this mesh for the multi-level start
  /// (ArapSolveOptions::coarseWarmStart): 0 when it has none, as below
  /// 2,000 free vertices. Without one a warm solve of 0 iterations leaves
  /// the free vertices where the warm start had them.
  int coarseLevels() const;
  /// Wall time of the constructor's precomputation, ms.
  double precomputeMs() const { return timings_.total; }
  /// The same, phase by phase.
  const PrecomputeTimings& precomputeTimings() const { return timings_; }

 private:
  struct Impl;
  /// The constructors' work after validation; `watch` runs from their start.
  void precompute(const MeshReport& report, Stopwatch& watch);

  Mesh2 rest_;
  std::vector<MeshPin> pins_;
  std::unique_ptr<const Impl> impl_;
  PrecomputeTimings timings_;
};

}  // namespace deform

#pragma once
/// Two-step, closed-form as-rigid-as-possible manipulation of planar meshes
/// [Igarashi, Moscovich & Hughes 2005, "As-rigid-as-possible shape
/// manipulation", §4].
///
/// Step 1 (similarity). For every triangle and each of its three corners k,
/// with (i, j) the opposite edge, the rest pose gives coordinates (x, y) of
/// corner k in the edge's frame: p_k = p_i + x p_ij + y R90 p_ij, p_ij = p_j − p_i.
/// The first pose U (#V×2) minimises
///
///   E1(U) = Σ_t Σ_{k∈t} ‖u_k − (u_i + x u_ij + y R90 u_ij)‖²
///
/// subject to U(pins) = targets: zero exactly when every triangle is a
/// rotated and uniformly scaled copy of its rest self. E1 is quadratic in the
/// coordinates, and in complex coordinates z = x + iy (R90 is a product by i)
/// it is zᴴ H z with H Hermitian and of the Laplacian's sparsity: one complex
/// sparse solve of size #free, with a matrix that depends only on the rest
/// mesh and the pins. (The equivalent real 2·#free system with 2×2 blocks has
/// four times the fill and took over twice as long to factor.)
///
/// Step 2 (scale adjustment). Each rest triangle is fitted to its step-1
/// triangle by a rotation R_t (the paper's similarity fit with its scale
/// normalised away; in 2-D that is the Procrustes rotation of the corners
/// about their centroids), and the final pose minimises
///
///   E2(U) = Σ_t Σ_{(i,j)∈edges(t)} w_ij ‖(u_i − u_j) − R_t (p_i − p_j)‖²
///
/// subject to U(pins) = targets: a Laplacian, one matrix for x and y, both
/// columns solved in one sweep. The paper weighs every edge 1; here the
/// default is ½ cot of the opposite angle (TwoStepWeights), which was
/// measured better on the benchmark bar (lower ARAP energy, far fewer
/// inverted triangles; see TwoStepArapOptions).
///
/// Both matrices are factored in the constructor; a solve is two
/// back-substitutions and one pass over the triangles, with no iteration.
/// Unlike the iterative ArapDeformer, the result is not a minimiser of the
/// ARAP energy, but it reproduces similarity (step 1) and rigid (step 2)
/// motions of the pins exactly and costs a fixed, small time per drag.
///
/// Components (triangles joined through shared vertices) follow ArapDeformer's
/// rules: one with no pin stays at rest, one with a single pin translates with
/// it, the others are solved (as independent blocks of the same systems).
/// Triangles that meet only at a vertex (a bow-tie) would leave step 1 free to
/// turn and scale one side about the joint; there E1 gains a term asking the
/// best-fit similarities of the triangles on either side of the joint to agree,
/// weighted like the triangles' own terms, so that E1 still vanishes exactly on
/// similarity motions. Meshes without such joints get the paper's E1 unchanged.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/methods/pin_deformer.h"

namespace deform {

/// Edge weights w_ij of step 2's energy E2.
enum class TwoStepWeights {
  /// Every triangle edge weighs 1: the paper's E2. It depends on the
  /// connectivity of the triangulation (grid diagonals weigh as much as the
  /// sides), not only on the shape.
  Uniform,
  /// ½ cot of the angle opposite the edge in each triangle, the weights of
  /// ArapDeformer's elements energy: E2 is then a discretisation of
  /// ∫ ‖∇u − R‖², and step 2 is one ARAP global step with the rotations
  /// fitted to step 1.
  Cotangent,
};

/// Options of the precomputation (they change the factored matrices).
struct TwoStepArapOptions {
  /// Cotangent by default. On test::barProblem (90° bend), uniform / cotangent:
  /// ARAP elements energy 0.339 / 0.313 and inverted triangles 2 / 0 for 976
  /// vertices; 0.375 / 0.343 and 7 / 1 for 9,850; 0.415 / 0.376 and 56 / 1
  /// for 99,382. The one triangle left (inside the bend, near the held end)
  /// is already collapsed to about zero area by step 1, which leaves its
  /// fitted rotation undetermined.
  TwoStepWeights fittingWeights = TwoStepWeights::Cotangent;
};

/// Most pins that may turn in one two-step solve: each turning pin's step-1
/// constraint holds #free complex numbers (16 MB at a million vertices).
constexpr int kMaxTurningPins = 32;

/// Precomputation for one mesh and one pin set; immutable, so `solve` may be
/// called from several threads at once.
class TwoStepArapDeformer final : public PinDeformer {
 public:
  /// Validates the mesh and pins and factors both systems.
  /// O(factorizations): a complex LDLᴴ with #free unknowns (about 3× the time
  /// of the real Laplacian's) and the real Laplacian's. Measured on the bench
  /// bar, two cores: 40 ms for 9,850 vertices, 1.05 s for 99,382.
  /// @param rest  rest mesh (validated again here; a clockwise component is flipped)
  /// @param pins  #P distinct pins held at their targets (resolvePins)
  /// @param options  step 2's edge weights
  /// @throws InvalidInput on an invalid mesh ("triangles/t", "vertices/i", ...)
  ///         or pins ("i": out of range, repeated, or every pin of a
  ///         component at one rest position, which leaves its rotation free)
  /// @throws NumericalFailure if a factorization fails
  TwoStepArapDeformer(Mesh2 rest, std::vector<MeshPin> pins, TwoStepArapOptions options = {});
  /// Vertex pins: #P distinct vertex indices.
  TwoStepArapDeformer(Mesh2 rest, const std::vector<int>& pins, TwoStepArapOptions options = {})
      : TwoStepArapDeformer(std::move(rest), vertexPins(pins), options) {}
  ~TwoStepArapDeformer();
  TwoStepArapDeformer(const TwoStepArapDeformer&) = delete;
  TwoStepArapDeformer& operator=(const TwoStepArapDeformer&) = delete;

  /// Deforms the mesh so the pins reach their targets (steps 1 and 2).
  /// O(fill of both factors + #F) per call, no iteration: 1.6 ms for 9,850
  /// vertices, 47 ms for 99,382 (bench bar, one thread).
  /// @param targets  #P×2 target positions, in pin order
  /// @return #V×2 deformed positions; pins sit exactly on their targets
  /// @throws InvalidInput ("targets": wrong row count; "targets/i": not finite)
  Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const override;
  /// With turning pins (`angles`: one per pin, radians, NaN for a pin that
  /// does not turn). Both steps turn the cells about a turning pin (its
  /// region as ArapDeformer's, within kTurnRadius): step 1 holds the
  /// best-fit similarity of the region's vertices to a rotation by the angle
  /// (at the scale step 1 gives the region without it), a complex linear
  /// constraint solved with the point pins' by their Schur complement, so the
  /// factored matrix stays the pin set's; step 2 keeps the angle as those
  /// cells' rotation. A pin's first turn costs one more back-substitution of
  /// step 1 (kept for its later turns, for the kMaxTurningPins pins that
  /// turned last).
  /// @throws InvalidInput as `solve`, and ("targets/i/angle") for an infinite
  ///         angle or more than kMaxTurningPins turning pins
  Eigen::MatrixX2d solveTurning(const Eigen::MatrixX2d& targets,
                                const std::vector<double>& angles) const override;

  /// Step 1 alone: the pose minimising E1, in which every triangle is as close
  /// to a similar copy of its rest self as possible (triangles may grow or
  /// shrink). Same arguments, result and errors as `solve`.
  Eigen::MatrixX2d similarityStep(const Eigen::MatrixX2d& targets) const;

  /// E1 of a #V×2 pose over all triangles (and joints): zero exactly when
  /// each component is moved by a similarity.
  /// @throws InvalidInput ("pose") on a wrong size or a non-finite entry
  double similarityEnergy(const Eigen::MatrixX2d& pose) const;

  const Mesh2& rest() const { return rest_; }
  const std::vector<MeshPin>& pins() const { return pins_; }
  /// Number of vertices solved for (not pinned, not held by a component rule).
  int freeCount() const;
  /// Number of vertices where triangles meet only at a corner (bow-ties),
  /// which get the coupling term of step 1.
  int jointCount() const;
  /// Names of the two factorizations, step 1's then step 2's
  /// (e.g. "eigen-amd+ldlt(complex), cholmod-amd+ldlt").
  std::string solverName() const;
  /// Wall time of the constructor's precomputation, ms.
  double precomputeMs() const { return precomputeMs_; }

 private:
  struct Impl;
  Mesh2 rest_;
  std::vector<MeshPin> pins_;
  std::unique_ptr<const Impl> impl_;
  double precomputeMs_ = 0;
};

}  // namespace deform

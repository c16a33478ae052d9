#pragma once
/// The pin-driven methods other than iterative ARAP, behind one interface, so
/// a session can keep each one's precomputation for its current pins.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"

namespace deform::server {

/// A method's precomputation for one mesh and one pin set; immutable, so
/// `deform` may be called from several threads at once.
class PinMethod {
 public:
  virtual ~PinMethod() = default;
  /// The deformed positions of every vertex.
  /// @param targets  #P×2 target positions, in pin order
  /// @throws InvalidInput ("targets", "targets/i": wrong count, not finite)
  virtual Eigen::MatrixX2d deform(const Eigen::MatrixX2d& targets) const = 0;
  /// Wall time of the precomputation, ms.
  double precomputeMs() const { return precomputeMs_; }

 protected:
  double precomputeMs_ = 0;
};

/// Parameters of the methods that have any.
struct PinMethodParameters {
  /// MLS weight exponent α.
  double alpha = 1;
  /// Thin-plate spline smoothing λ.
  double regularization = 0;
};

/// The cache key of a method with its parameters: methods whose
/// precomputation depends on a parameter get one entry per value.
std::string pinMethodKey(const std::string& method, const PinMethodParameters& parameters);

/// Builds the precomputation of `method` ("arap-two-step", "mls-rigid",
/// "mls-similarity", "mls-affine", "affine" or "tps") for `pins` on `mesh`.
/// The mesh-free methods (MLS, affine, tps) use the pins' rest positions as
/// control points and move every vertex, unreferenced ones included.
/// @param mesh  validated rest mesh
/// @param pins  #P distinct vertex indices
/// @throws InvalidInput from the core: too few pins or pins on a line for the
///         method ("rest"), coincident pin positions ("rest/i"), and the
///         deformers' own errors; std::invalid_argument for an unknown method
std::shared_ptr<const PinMethod> makePinMethod(const std::string& method,
                                               const PinMethodParameters& parameters,
                                               const Mesh2& mesh, const std::vector<int>& pins);

}  // namespace deform::server

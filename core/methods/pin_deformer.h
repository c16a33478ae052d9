#pragma once
/// The one verb of every method that moves a shape by dragging pins: given
/// where the pins are dragged, where every point goes.

#include <Eigen/Core>

namespace deform {

/// A method's precomputation for one rest shape and one pin set. Immutable:
/// `solve` may be called from several threads at once, and new pins mean a
/// new object.
class PinDeformer {
 public:
  virtual ~PinDeformer() = default;
  /// The deformed positions of every point (mesh vertex, evaluation point).
  /// @param targets  #P×2 target positions of the pins, in pin order
  /// @return #V×2 deformed positions, in point order
  /// @throws InvalidInput ("targets": wrong row count; "targets/i": not finite)
  virtual Eigen::MatrixX2d solve(const Eigen::MatrixX2d& targets) const = 0;
};

}  // namespace deform

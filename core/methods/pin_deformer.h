#pragma once
/// The one verb of every method that moves a shape by dragging pins: given
/// where the pins are dragged, where every point goes.

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "core/base/errors.h"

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
  /// The same with turning pins: #P angles in radians, NaN for a pin that
  /// does not turn (see ArapSolveOptions::pinAngles). Methods whose pins are
  /// bare points have nothing to turn and refuse any angle.
  /// @throws InvalidInput ("targets/i/angle": the method does not turn pins)
  virtual Eigen::MatrixX2d solveTurning(const Eigen::MatrixX2d& targets,
                                        const std::vector<double>& angles) const {
    for (std::size_t p = 0; p < angles.size(); ++p)
      if (!std::isnan(angles[p]))
        throw InvalidInput("this method's pins are points, with no orientation to turn",
                           "targets/" + std::to_string(p) + "/angle");
    return solve(targets);
  }
};

}  // namespace deform

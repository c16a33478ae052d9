#include "core/render/markers.h"

#include <string>

#include "core/base/errors.h"

namespace deform {

int nearestVertex(const Eigen::MatrixX2d& positions, const std::vector<int>& candidates,
                  const Eigen::Vector2d& point) {
  if (candidates.empty()) throw InvalidInput("no candidate vertices", "candidates");
  int nearest = -1;
  double best = 0;
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const int v = candidates[i];
    if (v < 0 || v >= positions.rows())
      throw InvalidInput("vertex " + std::to_string(v) + " is out of range",
                         "candidates/" + std::to_string(i));
    const double distance = (positions.row(v).transpose() - point).squaredNorm();
    if (nearest < 0 || distance < best) nearest = v, best = distance;
  }
  return nearest;
}

}  // namespace deform

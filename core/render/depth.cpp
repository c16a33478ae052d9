#include "core/render/depth.h"

#include <limits>

namespace deform {

Eigen::VectorXd triangleDepthFromPins(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                      const Eigen::VectorXd& pinDepth) {
  Eigen::VectorXd depth = Eigen::VectorXd::Zero(mesh.triangleCount());
  if (pins.empty()) return depth;
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    const Eigen::RowVector2d centroid =
        (mesh.vertices.row(mesh.triangles(t, 0)) + mesh.vertices.row(mesh.triangles(t, 1)) +
         mesh.vertices.row(mesh.triangles(t, 2))) /
        3.0;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t p = 0; p < pins.size(); ++p) {
      const double distance = (pins[p].rest(mesh).transpose() - centroid).squaredNorm();
      if (distance < best) best = distance, depth[t] = pinDepth[static_cast<Eigen::Index>(p)];
    }
  }
  return depth;
}

}  // namespace deform

#include "bench/bar_problem.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/mesh/shapes.h"

namespace deform::bench {

BarProblem makeBarProblem(int ny) {
  BarProblem problem;
  problem.ny = ny;
  problem.mesh = makeBar(ny);
  const int nx = 4 * (ny - 1) + 1;
  for (int j = 0; j < ny; ++j) problem.pins.push_back(j * nx);
  for (int j = 0; j < ny; ++j) problem.pins.push_back(j * nx + nx - 1);
  problem.targets = swungTargets(problem, kSwingDegrees);
  return problem;
}

Eigen::MatrixX2d swungTargets(const BarProblem& problem, double degrees) {
  const double angle = degrees * M_PI / 180;
  const Eigen::Rotation2Dd rotation(angle);
  const Eigen::Vector2d centre(0, 0.5);
  const std::size_t leftCount = problem.pins.size() / 2;
  Eigen::MatrixX2d targets(problem.pins.size(), 2);
  for (std::size_t p = 0; p < problem.pins.size(); ++p) {
    const Eigen::Vector2d rest = problem.mesh.vertices.row(problem.pins[p]).transpose();
    const Eigen::Vector2d target = p < leftCount ? rest : centre + rotation * (rest - centre);
    targets.row(static_cast<Eigen::Index>(p)) = target.transpose();
  }
  return targets;
}

FreeBlock freeBlock(const BarProblem& problem) {
  FreeBlock block;
  block.freeIndex.assign(problem.mesh.vertexCount(), 0);
  for (int v : problem.pins) block.freeIndex[v] = -1;
  for (int v = 0; v < problem.mesh.vertexCount(); ++v) {
    if (block.freeIndex[v] < 0) continue;
    block.freeIndex[v] = static_cast<int>(block.vertices.size());
    block.vertices.push_back(v);
  }
  return block;
}

int invertedTriangles(const Mesh2& mesh, const Eigen::MatrixX2d& pose) {
  int count = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    const Eigen::Vector2d a = pose.row(mesh.triangles(t, 0)).transpose();
    const Eigen::Vector2d b = pose.row(mesh.triangles(t, 1)).transpose();
    const Eigen::Vector2d c = pose.row(mesh.triangles(t, 2)).transpose();
    const Eigen::Vector2d u = b - a, v = c - a;
    if (u.x() * v.y() - u.y() * v.x() <= 0) ++count;
  }
  return count;
}

}  // namespace deform::bench

#include "bench/cgal_bench.h"

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_deformation.h>
#include <CGAL/version_macros.h>

#include <stdexcept>
#include <vector>

#include "bench/bench_support.h"

namespace deform::bench {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using Vertex = SurfaceMesh::Vertex_index;
/// The defaults: ORIGINAL_ARAP, cotangent weights, Eigen SparseLU.
using Deformation = CGAL::Surface_mesh_deformation<SurfaceMesh>;

SurfaceMesh toSurfaceMesh(const Mesh2& mesh, std::vector<Vertex>& handles) {
  SurfaceMesh surface;
  handles.reserve(static_cast<std::size_t>(mesh.vertexCount()));
  for (int v = 0; v < mesh.vertexCount(); ++v)
    handles.push_back(
        surface.add_vertex(Kernel::Point_3(mesh.vertices(v, 0), mesh.vertices(v, 1), 0)));
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    const auto face = surface.add_face(handles[mesh.triangles(t, 0)], handles[mesh.triangles(t, 1)],
                                       handles[mesh.triangles(t, 2)]);
    if (face == SurfaceMesh::null_face())
      throw std::runtime_error("CGAL rejected triangle " + std::to_string(t));
  }
  return surface;
}

void setTargets(Deformation& deformation, const BarProblem& problem,
                const std::vector<Vertex>& handles) {
  for (std::size_t p = 0; p < problem.pins.size(); ++p) {
    const auto row = static_cast<Eigen::Index>(p);
    deformation.set_target_position(
        handles[problem.pins[p]],
        Kernel::Point_3(problem.targets(row, 0), problem.targets(row, 1), 0));
  }
}

}  // namespace

std::string cgalVersion() { return CGAL_VERSION_STR; }

CgalMeasurements measureCgal(const BarProblem& problem, int iterations, int repeats) {
  std::vector<Vertex> handles;
  SurfaceMesh surface = toSurfaceMesh(problem.mesh, handles);
  Deformation deformation(surface);
  deformation.insert_roi_vertices(surface.vertices().begin(), surface.vertices().end());
  for (int v : problem.pins) deformation.insert_control_vertex(handles[v]);

  CgalMeasurements out;
  const auto start = Clock::now();
  const bool prepared = deformation.preprocess();
  out.preprocessMs = msSince(start);
  if (!prepared) throw std::runtime_error("CGAL's preprocess failed");

  std::vector<double> perIteration;
  for (int r = 0; r < repeats; ++r) {
    deformation.reset();  // back to the rest pose (targets too)
    setTargets(deformation, problem, handles);
    const auto run = Clock::now();
    deformation.deform(static_cast<unsigned>(iterations), 0.0);
    perIteration.push_back(msSince(run) / iterations);
  }
  out.iterationMs = median(std::move(perIteration));
  out.pose.resize(problem.mesh.vertexCount(), 2);
  for (int v = 0; v < problem.mesh.vertexCount(); ++v) {
    const auto& point = surface.point(handles[v]);
    out.pose(v, 0) = point.x();
    out.pose(v, 1) = point.y();
  }
  return out;
}

}  // namespace deform::bench

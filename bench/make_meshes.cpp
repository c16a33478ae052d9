/// deform-make-meshes: writes the planar test meshes of data/ (disk.obj and
/// bump-domain.obj), meshed by the project's own CGAL mesher
/// (core/cutout/cgal_mesher.h) from outlines given here, so that they can be remade
/// and checked against their description in data/README.md.
///
///   deform-make-meshes DIR     writes DIR/disk.obj and DIR/bump-domain.obj
///
/// The outlines are fixed polygons and the mesher is deterministic, so the
/// same CGAL version gives the same files.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "core/cutout/cgal_mesher.h"
#include "core/cutout/cutout.h"
#include "core/mesh/mesh.h"
#include "core/mesh/mesh_io.h"

namespace deform::bench {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Vertices on the boundary circles: 128 keeps the inscribed polygon's area
/// within 0.04% of the circle's, (2π/128)²/6.
constexpr int kCircleVertices = 128;

/// `count` points on the circle of `radius` about (cx, cy), counter-clockwise
/// from angle `start` to `start + sweep` (both ends included when the arc is
/// open, the start only for a full turn).
Ring arc(double cx, double cy, double radius, double start, double sweep, int count) {
  Ring ring;
  const bool full = std::abs(sweep) >= 2 * kPi;
  const int steps = full ? count : count - 1;
  for (int k = 0; k < count; ++k) {
    const double angle = start + sweep * k / steps;
    ring.emplace_back(cx + radius * std::cos(angle), cy + radius * std::sin(angle));
  }
  return ring;
}

/// The unit disk about the origin.
Polygon disk() { return {arc(0, 0, 1, 0, 2 * kPi, kCircleVertices), {}}; }

/// The square [−1, 1]² with a half-disk bump of radius 0.5 on its top side
/// (centred on x = 0) and a round hole of radius 0.3 about (0, −0.2): one
/// component with two boundary loops, straight sides meeting a curved one at
/// right angles, and a concave corner each side of the bump.
Polygon bumpDomain() {
  Polygon polygon;
  Ring& outer = polygon.outer;
  outer = {{-1, -1}, {1, -1}, {1, 1}};
  // Top side, right to left, with the bump's arc from angle 0 to π.
  const Ring bump = arc(0, 1, 0.5, 0, kPi, kCircleVertices / 2 + 1);
  outer.insert(outer.end(), bump.begin(), bump.end());
  outer.emplace_back(-1, 1);
  // The hole runs clockwise (negative area), as traceOutlines gives holes.
  polygon.holes.push_back(arc(0, -0.2, 0.3, 0, -2 * kPi, kCircleVertices));
  return polygon;
}

void write(const std::filesystem::path& path, const Mesh2& mesh) {
  std::ofstream out(path, std::ios::binary);
  out << writeObj(mesh);
  if (!out) throw std::runtime_error("cannot write " + path.string());
  double area = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) area += signedArea(mesh, t);
  std::cout << path.string() << ": " << formatCount(mesh.vertexCount()) << " vertices, "
            << formatCount(mesh.triangleCount()) << " triangles, area " << formatEnergy(area)
            << "\n";
}

constexpr const char* kUsage =
    "usage: deform-make-meshes DIR\n"
    "  writes DIR/disk.obj and DIR/bump-domain.obj (the planar meshes of data/)\n";

int run(int argc, char** argv) {
  if (argc == 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::cout << kUsage;
    return 0;
  }
  if (argc != 2) throw UsageError("needs the output folder");
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);

  // Triangles of at most 0.002 (unit disk: about 3,000 triangles) at the
  // mesher's default 25° angle bound.
  MeshingOptions options;
  options.maxArea = 0.002;
  Mesh2 diskMesh = meshPolygons({disk()}, options);
  validateMesh(diskMesh);
  write(dir / "disk.obj", diskMesh);

  Mesh2 bumpMesh = meshPolygons({bumpDomain()}, options);
  validateMesh(bumpMesh);
  write(dir / "bump-domain.obj", bumpMesh);
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  return deform::bench::benchMain("deform-make-meshes", deform::bench::kUsage,
                                  [&] { return deform::bench::run(argc, argv); });
}

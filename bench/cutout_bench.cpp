/// deform-cutout-bench: meshing the cut-outs of data/ by density, and, with the
/// textured rasterizer, rendering them by output size and triangle count.
///
///   deform-cutout-bench [--data DIR] [--repeats N]
///
/// Prints one markdown table per measurement. Times are medians over repeats;
/// the ratios compare with the sparsest density (meshing) or the smallest
/// output (rendering) measured in the same run.

#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "core/cutout/cgal_mesher.h"
#include "core/cutout/cutout.h"
#include "core/image/image.h"
#include "core/render/raster.h"

namespace deform::bench {
namespace {

constexpr const char* kUsage =
    "usage: deform-cutout-bench [--data DIR] [--repeats N]\n"
    "  --data DIR    folder with puffin.png, caterpillar.png, ballerina.png; default the "
    "project's data/\n"
    "  --repeats N   repeats of each timing, medians reported; default 5\n";
const char* const kImages[] = {"puffin.png", "caterpillar.png", "ballerina.png"};
/// Largest triangle areas, px², from sparse to dense.
const double kDensities[] = {64, 16, 4, 1};

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (bytes.str().empty()) throw std::runtime_error(path + " is empty");
  return bytes.str();
}

void meshingTable(const std::string& dataDir, int repeats) {
  Table table({"image", "max area px²", "triangles", "trace ms", "mesh ms", "mesh / sparsest"});
  for (const char* name : kImages) {
    const ImageRgba8 image = decodeImage(readFile(dataDir + "/" + name));
    std::vector<Polygon> polygons;
    const double traceMs = medianMs(repeats, [&] { polygons = traceOutlines(image); });
    double sparsest = 0;
    for (double area : kDensities) {
      MeshingOptions options;
      options.maxArea = area;
      Mesh2 mesh;
      const double meshMs = medianMs(repeats, [&] { mesh = meshPolygons(polygons, options); });
      if (sparsest == 0) sparsest = meshMs;
      table.addRow({name, formatMs(area), formatCount(mesh.triangleCount()), formatMs(traceMs),
                    formatMs(meshMs), formatRatio(meshMs / sparsest)});
    }
  }
  std::cout << "Meshing (expand 2 px, 25° minimum angle):\n\n" << table.toMarkdown() << "\n";
}

/// Rendering the puffin, turned 30° about its centre, textured, by output
/// size and triangle count; PNG encoding timed apart, as renders are answered
/// (kFastPng: zlib level 1, up filter) and with the default options.
void renderingTable(const std::string& dataDir, int repeats) {
  const ImageRgba8 image = decodeImage(readFile(dataDir + "/puffin.png"));
  const std::vector<Polygon> polygons = traceOutlines(image);
  Table table({"triangles", "output px", "render ms", "PNG ms (fast)", "total ms (fast)",
               "PNG ms (default)", "default / fast bytes", "render / smallest"});
  for (double area : {16.0, 2.4, 1.0}) {
    MeshingOptions meshing;
    meshing.maxArea = area;
    const Mesh2 mesh = meshPolygons(polygons, meshing);
    const Eigen::Vector2d centre(image.width / 2.0, image.height / 2.0);
    const double angle = 30 * M_PI / 180;
    Eigen::Matrix2d R;
    R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
    const Eigen::MatrixX2d pose =
        ((mesh.vertices.rowwise() - centre.transpose()) * R.transpose()).rowwise() +
        centre.transpose();
    double smallest = 0;
    for (int side : {256, 1024, 2048}) {
      RenderOptions options;
      options.width = options.height = side;
      ImageRgba8 picture;
      const double renderMs =
          medianMs(repeats, [&] { picture = renderTextured(mesh, pose, &image, options); });
      std::vector<std::uint8_t> fast, usual;
      const double fastMs = medianMs(repeats, [&] { fast = encodePng(picture, kFastPng); });
      const double usualMs = medianMs(repeats, [&] { usual = encodePng(picture); });
      if (smallest == 0) smallest = renderMs;
      table.addRow({formatCount(mesh.triangleCount()), std::to_string(side) + "²",
                    formatMs(renderMs), formatMs(fastMs), formatMs(renderMs + fastMs),
                    formatMs(usualMs), formatRatio(double(usual.size()) / double(fast.size())),
                    formatRatio(renderMs / smallest)});
    }
  }
  std::cout << "Rendering (puffin turned 30°, textured, fit viewport):\n\n"
            << table.toMarkdown() << "\n";
}

struct CutoutOptions {
  std::string dataDir = DEFORM_REPO_DATA;
  int repeats = 5;
};

CutoutOptions parseArguments(int argc, char** argv) {
  CutoutOptions options;
  parseFlags(argc, argv,
             {textFlag("--data", options.dataDir), positiveFlag("--repeats", options.repeats)});
  return options;
}

int run(const CutoutOptions& options) {
  std::cout << "deform-cutout-bench: meshing the cut-outs by density, rendering by size\n"
            << machineDescription() << "\n";
  meshingTable(options.dataDir, options.repeats);
  renderingTable(options.dataDir, options.repeats);
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-cutout-bench", kUsage, [&] { return run(parseArguments(argc, argv)); });
}

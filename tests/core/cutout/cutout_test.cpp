#include "core/cutout/cutout.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <string>

#include "core/base/errors.h"
#include "core/cutout/cgal_mesher.h"
#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "core/render/heatmap.h"
#include "tests/data_files.h"

using namespace deform;

namespace {

constexpr double kPi = 3.14159265358979323846;
/// Mesh area against the thresholded pixel count (issue 4, §3).
constexpr double kAreaTolerance = 0.02;
/// Area of a smooth synthetic shape against its exact area: Douglas–Peucker
/// keeps vertices on the outline, so its chords cut convex arcs (by up to the
/// 0.5 px tolerance), about 2% of a 15 px disk.
constexpr double kSmoothAreaTolerance = 0.03;
/// The angle bound the mesher is asked for, less rounding.
constexpr double kMinAngleDegrees = 25.0 - 1e-9;

double meshArea(const Mesh2& mesh) {
  double area = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) area += signedArea(mesh, t);
  return area;
}

double minAngleDegrees(const Mesh2& mesh) {
  double smallest = 180;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d a = mesh.vertices.row(mesh.triangles(t, k));
      const Eigen::Vector2d b = mesh.vertices.row(mesh.triangles(t, (k + 1) % 3));
      const Eigen::Vector2d c = mesh.vertices.row(mesh.triangles(t, (k + 2) % 3));
      const double cosine = (b - a).normalized().dot((c - a).normalized());
      smallest = std::min(smallest, std::acos(std::clamp(cosine, -1.0, 1.0)) * 180 / kPi);
    }
  return smallest;
}

/// Pixels with alpha ≥ 128, i.e. alpha/255 ≥ ½.
int opaquePixelCount(const ImageRgba8& image) {
  int count = 0;
  for (std::size_t k = 3; k < image.pixels.size(); k += 4) count += image.pixels[k] >= 128;
  return count;
}

/// A black picture whose alpha is the coverage of `inside` (4×4 samples per pixel).
ImageRgba8 syntheticImage(int width, int height,
                          const std::function<bool(double, double)>& inside) {
  ImageRgba8 image{width, height, std::vector<std::uint8_t>(std::size_t(width) * height * 4, 0)};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      int hits = 0;
      for (int sy = 0; sy < 4; ++sy)
        for (int sx = 0; sx < 4; ++sx) hits += inside(x + (sx + 0.5) / 4, y + (sy + 0.5) / 4);
      image.pixels[(std::size_t(y) * width + x) * 4 + 3] =
          std::uint8_t(std::lround(hits * 255.0 / 16));
    }
  return image;
}

auto disk(double cx, double cy, double r) {
  return [=](double x, double y) { return (x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r; };
}

CutoutOptions exact() {
  CutoutOptions options;
  options.expand = 0;
  return options;
}

}  // namespace

TEST_CASE("Meshing each cut-out of data/ matches its alpha area and meets the angle bound",
          "[cutout]") {
  const std::string name = GENERATE(as<std::string>{}, "puffin", "caterpillar", "ballerina");
  const ImageRgba8 image = decodeImage(test::dataFile(name + ".png"));
  const std::vector<Polygon> polygons = traceOutlines(image, exact());
  Mesh2 mesh = meshPolygons(polygons);
  const MeshReport report = validateMesh(mesh);
  CHECK(report.flippedComponents.empty());
  CHECK(report.unreferencedVertices.empty());
  CHECK(int(polygons.size()) == report.componentCount);

  const double expected = opaquePixelCount(image);
  const double area = meshArea(mesh);
  INFO(name << ": mesh area " << area << " px², alpha ≥ 128 on " << expected << " px, "
            << mesh.triangleCount() << " triangles, min angle " << minAngleDegrees(mesh));
  CHECK(std::abs(area - expected) <= kAreaTolerance * expected);
  double polygonsArea = 0;
  for (const Polygon& p : polygons) polygonsArea += polygonArea(p);
  CHECK(area == Approx(polygonsArea).epsilon(1e-9));  // the mesh covers exactly the outlines
  CHECK(minAngleDegrees(mesh) >= kMinAngleDegrees);

  // No triangle exceeds the area bound.
  const MeshingOptions defaults;
  for (int t = 0; t < mesh.triangleCount(); ++t) REQUIRE(signedArea(mesh, t) <= defaults.maxArea);

  if (name == "puffin") {
    // A picture to look at: the cut-out's wireframe on the light end of the
    // colour map, y down like the image.
    HeatmapOptions picture;
    picture.wireframe = true;
    picture.yUp = false;
    const auto png =
        encodePng(renderHeatmap(mesh, Eigen::VectorXd::Ones(mesh.vertexCount()), picture));
    std::ofstream("cutout_puffin_wireframe.png", std::ios::binary)
        .write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
  }
}

TEST_CASE("Expanding grows the outline outward by about the requested distance", "[cutout]") {
  const ImageRgba8 image = syntheticImage(80, 80, disk(40, 40, 20));
  CutoutOptions options;  // expand = 2 by default
  const auto polygons = traceOutlines(image, options);
  REQUIRE(polygons.size() == 1);
  CHECK(polygonArea(polygons[0]) == Approx(kPi * 22 * 22).epsilon(kSmoothAreaTolerance));
  Mesh2 mesh = meshPolygons(polygons);
  validateMesh(mesh);
}

TEST_CASE("Separate pieces stay one mesh with one component each", "[cutout]") {
  auto a = disk(25, 30, 15), b = disk(75, 30, 12);
  const ImageRgba8 image =
      syntheticImage(100, 60, [&](double x, double y) { return a(x, y) || b(x, y); });
  const auto polygons = traceOutlines(image, exact());
  REQUIRE(polygons.size() == 2);
  CHECK(polygonArea(polygons[0]) > polygonArea(polygons[1]));  // largest first
  for (const Polygon& p : polygons) {
    CHECK(ringArea(p.outer) > 0);
    CHECK(p.holes.empty());
  }
  Mesh2 mesh = meshPolygons(polygons);
  const MeshReport report = validateMesh(mesh);
  CHECK(report.componentCount == 2);
  CHECK(meshArea(mesh) == Approx(kPi * (15 * 15 + 12 * 12)).epsilon(kSmoothAreaTolerance));
}

TEST_CASE("A ring keeps its hole empty, and an island in the hole is a piece of its own",
          "[cutout]") {
  auto ring = [](double x, double y) {
    const double r2 = (x - 50) * (x - 50) + (y - 50) * (y - 50);
    return (r2 <= 40 * 40 && r2 >= 25 * 25) || r2 <= 10 * 10;
  };
  const ImageRgba8 image = syntheticImage(100, 100, ring);
  const auto polygons = traceOutlines(image, exact());
  REQUIRE(polygons.size() == 2);
  REQUIRE(polygons[0].holes.size() == 1);
  CHECK(ringArea(polygons[0].holes[0]) < 0);
  CHECK(polygons[1].holes.empty());
  Mesh2 mesh = meshPolygons(polygons);
  const MeshReport report = validateMesh(mesh);
  CHECK(report.componentCount == 2);
  CHECK(meshArea(mesh) ==
        Approx(kPi * (40 * 40 - 25 * 25 + 10 * 10)).epsilon(kSmoothAreaTolerance));
  // No triangle's centroid lies in the hole's gap.
  for (int t = 0; t < mesh.triangleCount(); ++t) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) c += mesh.vertices.row(mesh.triangles(t, k)).transpose() / 3;
    const double r = (c - Eigen::Vector2d(50, 50)).norm();
    REQUIRE(!(r > 11 && r < 24));
  }
  CHECK(minAngleDegrees(mesh) >= kMinAngleDegrees);
}

TEST_CASE("A speck below minSpeckArea is dropped", "[cutout]") {
  auto big = disk(30, 30, 15);
  // A 3×3 square: 9 px² < 16 px².
  auto speck = [](double x, double y) { return x >= 60 && x < 63 && y >= 10 && y < 13; };
  const ImageRgba8 image =
      syntheticImage(80, 60, [&](double x, double y) { return big(x, y) || speck(x, y); });
  CHECK(traceOutlines(image, exact()).size() == 1);
  CutoutOptions keepSpecks = exact();
  keepSpecks.minSpeckArea = 4;
  CHECK(traceOutlines(image, keepSpecks).size() == 2);
}

TEST_CASE("An opaque picture is cut out by its difference from the border colour", "[cutout]") {
  ImageRgba8 image{60, 50, std::vector<std::uint8_t>(60 * 50 * 4, 255)};  // opaque white
  for (int y = 10; y < 30; ++y)
    for (int x = 15; x < 45; ++x)
      for (int c = 0; c < 3; ++c) image.pixels[(std::size_t(y) * 60 + x) * 4 + c] = 40;
  CutoutOptions unsimplified = exact();
  unsimplified.simplifyTolerance = 0;
  const auto polygons = traceOutlines(image, unsimplified);
  REQUIRE(polygons.size() == 1);
  // The outline runs between pixel centres; marching squares cuts each of the
  // four corners by ⅛ px².
  CHECK(polygonArea(polygons[0]) == Approx(20 * 30 - 0.5).epsilon(1e-9));
  // Simplified within ½ px: off by at most ½ px along the 100 px perimeter.
  const auto simplified = traceOutlines(image, exact());
  REQUIRE(simplified.size() == 1);
  CHECK(std::abs(polygonArea(simplified[0]) - 600) <= 0.5 * 100);
}

TEST_CASE("Pictures with nothing to cut out are rejected", "[cutout]") {
  ImageRgba8 transparent{16, 16, std::vector<std::uint8_t>(16 * 16 * 4, 0)};
  CHECK_THROWS_AS(traceOutlines(transparent), InvalidInput);
  ImageRgba8 faint = transparent;
  for (std::size_t k = 3; k < faint.pixels.size(); k += 4) faint.pixels[k] = 100;  // below ½
  CHECK_THROWS_AS(traceOutlines(faint), InvalidInput);
  ImageRgba8 uniform{16, 16, std::vector<std::uint8_t>(16 * 16 * 4, 255)};
  CHECK_THROWS_AS(traceOutlines(uniform), InvalidInput);
  CHECK_THROWS_AS(traceOutlines(ImageRgba8{}), InvalidInput);
  const ImageRgba8 dot = syntheticImage(20, 20, disk(10, 10, 1.5));  // only a speck
  CHECK_THROWS_AS(traceOutlines(dot, exact()), InvalidInput);
  CHECK_THROWS_AS(meshPolygons({}), InvalidInput);
}

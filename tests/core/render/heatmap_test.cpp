#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <limits>

#include "core/base/errors.h"
#include "core/image/image.h"
#include "core/mesh/shapes.h"
#include "core/render/heatmap.h"

using namespace deform;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Largest difference per channel allowed against a reference viridis colour
/// (pixels a little inside the shape see values a little off the ends).
constexpr int kColourTolerance = 6;

using Rgb = std::array<int, 3>;
const Rgb kViridisLow = {68, 1, 84}, kViridisMid = {33, 145, 140}, kViridisHigh = {253, 231, 37};

const std::uint8_t* pixelAt(const ImageRgba8& image, int x, int y) {
  return &image.pixels[(std::size_t(y) * image.width + x) * 4];
}
int alphaAt(const ImageRgba8& image, int x, int y) { return pixelAt(image, x, y)[3]; }

/// Largest channel difference between the pixel's colour and `colour`.
int colourDistance(const ImageRgba8& image, int x, int y, const Rgb& colour) {
  const std::uint8_t* p = pixelAt(image, x, y);
  int d = 0;
  for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(p[c] - colour[c]));
  return d;
}

/// The picture's layout as seen from its pixels: where the opaque legend
/// strip starts (column 0 is transparent margin above it), and the box of the
/// pixels with any coverage above it.
struct Layout {
  int legendTop = -1;
  int left = 1 << 30, right = -1, top = 1 << 30, bottom = -1;
};

Layout findLayout(const ImageRgba8& image) {
  Layout layout;
  for (int y = 0; y < image.height && layout.legendTop < 0; ++y)
    if (alphaAt(image, 0, y) == 255) layout.legendTop = y;
  for (int y = 0; y < layout.legendTop; ++y)
    for (int x = 0; x < image.width; ++x)
      if (alphaAt(image, x, y) > 0) {
        layout.left = std::min(layout.left, x);
        layout.right = std::max(layout.right, x);
        layout.top = std::min(layout.top, y);
        layout.bottom = std::max(layout.bottom, y);
      }
  return layout;
}

/// An annulus with radii 0.5 and 1 about the origin, as a polar grid.
Mesh2 annulus() {
  Mesh2 mesh = makeGrid(49, 7, 0.0, 0.5, 2 * kPi, 1.0);
  for (int v = 0; v < mesh.vertexCount(); ++v) {
    const double angle = mesh.vertices(v, 0), radius = mesh.vertices(v, 1);
    mesh.vertices.row(v) << radius * std::cos(angle), radius * std::sin(angle);
  }
  return mesh;
}

}  // namespace

TEST_CASE("A heat map of x runs through viridis from left to right above a legend", "[heatmap]") {
  const Mesh2 mesh = makeGrid(41, 11, 0.0, 0.0, 4.0, 1.0);
  const Eigen::VectorXd x = mesh.vertices.col(0) / 4.0;
  const ImageRgba8 image = renderHeatmap(mesh, x);
  REQUIRE(image.width == HeatmapOptions{}.width);
  REQUIRE(image.pixels.size() == std::size_t(image.width) * image.height * 4);

  const Layout layout = findLayout(image);
  REQUIRE(layout.legendTop > 0);
  REQUIRE(layout.bottom > layout.top);
  CHECK(layout.bottom < layout.legendTop);
  const double aspect =
      double(layout.right - layout.left + 1) / double(layout.bottom - layout.top + 1);
  CHECK(aspect == Approx(4.0).epsilon(0.03));

  const int middle = (layout.top + layout.bottom) / 2;
  CHECK(colourDistance(image, layout.left + 1, middle, kViridisLow) <= kColourTolerance);
  CHECK(colourDistance(image, (layout.left + layout.right) / 2, middle, kViridisMid) <=
        kColourTolerance);
  CHECK(colourDistance(image, layout.right - 1, middle, kViridisHigh) <= kColourTolerance);
  CHECK(alphaAt(image, layout.left + 1, middle) == 255);

  // Transparent around the shape: the corners and the gap above the legend.
  CHECK(alphaAt(image, 0, 0) == 0);
  CHECK(alphaAt(image, image.width - 1, 0) == 0);
  CHECK(alphaAt(image, layout.left + 1, layout.legendTop - 1) == 0);

  // The legend strip is opaque; it holds the colour bar's ends and dark text.
  bool barLow = false, barHigh = false, ink = false, opaque = true;
  for (int y = layout.legendTop; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      opaque = opaque && alphaAt(image, x, y) == 255;
      barLow = barLow || colourDistance(image, x, y, kViridisLow) <= 2;
      barHigh = barHigh || colourDistance(image, x, y, kViridisHigh) <= 2;
      ink = ink || colourDistance(image, x, y, {38, 38, 38}) <= 2;
    }
  CHECK(opaque);
  CHECK(barLow);
  CHECK(barHigh);
  CHECK(ink);

  // y up (the default) puts high y at the top of the picture; y down flips it.
  const Eigen::VectorXd y = mesh.vertices.col(1);
  const ImageRgba8 up = renderHeatmap(mesh, y);
  HeatmapOptions yDown;
  yDown.yUp = false;
  const ImageRgba8 down = renderHeatmap(mesh, y, yDown);
  const int centre = (layout.left + layout.right) / 2;
  CHECK(colourDistance(up, centre, layout.top + 1, kViridisHigh) <= kColourTolerance);
  CHECK(colourDistance(down, centre, layout.top + 1, kViridisLow) <= kColourTolerance);
}

TEST_CASE("A heat map has an anti-aliased outline, a faint wireframe, ringed markers and cased segments",
          "[heatmap]") {
  const Mesh2 mesh = annulus();
  const Eigen::VectorXd values = (mesh.vertices.col(0).array() + 1.0) * 1.25;
  HeatmapOptions plainOptions;
  plainOptions.high = 2.5;
  HeatmapOptions wireOptions = plainOptions;
  wireOptions.wireframe = true;
  HeatmapOptions options = wireOptions;
  options.markers = {{0.75, 0.0}, {0.0, -0.75}, {-0.6, 0.45}};
  options.segments = {{{0.3, -0.8}, {0.8, -0.3}}};
  const ImageRgba8 plain = renderHeatmap(mesh, values, plainOptions);
  const ImageRgba8 wire = renderHeatmap(mesh, values, wireOptions);
  const ImageRgba8 image = renderHeatmap(mesh, values, options);

  // A look at the result: open heatmap_example.png in the build tree.
  const std::vector<std::uint8_t> png = encodePng(image);
  std::ofstream("heatmap_example.png", std::ios::binary)
      .write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
  CHECK(decodeImage(std::string(png.begin(), png.end())).pixels == image.pixels);

  const Layout layout = findLayout(plain);
  REQUIRE(layout.legendTop > 0);
  int partial = 0;
  for (int y = 0; y < layout.legendTop; ++y)
    for (int x = 0; x < plain.width; ++x) {
      const int a = alphaAt(plain, x, y);
      partial += a > 0 && a < 255;
    }
  // Both circles of the outline, about 2π(R + r) pixels long, are smoothed.
  const double radius = (layout.right - layout.left + 1) / 2.0;
  CHECK(partial > 2 * kPi * 1.5 * radius * 0.8);
  // The hole is transparent.
  CHECK(alphaAt(plain, (layout.left + layout.right) / 2, (layout.top + layout.bottom) / 2) == 0);

  // The wireframe darkens the shape here and there and keeps its outline.
  int darkened = 0;
  bool sameAlpha = true;
  for (std::size_t p = 0; p < plain.pixels.size(); p += 4) {
    sameAlpha = sameAlpha && wire.pixels[p + 3] == plain.pixels[p + 3];
    darkened += wire.pixels[p] + wire.pixels[p + 1] + wire.pixels[p + 2] + 30 <
                plain.pixels[p] + plain.pixels[p + 1] + plain.pixels[p + 2];
  }
  CHECK(sameAlpha);
  CHECK(darkened > 500);

  // Each marker: a dark centre, and a white ring nearby (viridis has no white).
  for (const Eigen::Vector2d& m : options.markers) {
    const int cx = layout.left + int(std::lround((m.x() + 1) * radius));
    const int cy = layout.top + int(std::lround((1 - m.y()) * radius));
    int darkest = 255 * 3, whitest = 0;
    for (int dy = -10; dy <= 10; ++dy)
      for (int dx = -10; dx <= 10; ++dx) {
        const std::uint8_t* p = pixelAt(image, cx + dx, cy + dy);
        if (std::abs(dx) <= 2 && std::abs(dy) <= 2) darkest = std::min(darkest, p[0] + p[1] + p[2]);
        whitest = std::max(whitest, int(std::min({p[0], p[1], p[2]})));
      }
    CHECK(darkest < 3 * 50);
    CHECK(whitest > 240);
  }
  // The segment: dark all along (a line, not dots at its ends), in a white
  // casing; the plain picture is dark nowhere there.
  const auto [a, b] = options.segments[0];
  for (const double t : {0.25, 0.5, 0.75}) {
    const Eigen::Vector2d m = a + t * (b - a);
    const int cx = layout.left + int(std::lround((m.x() + 1) * radius));
    const int cy = layout.top + int(std::lround((1 - m.y()) * radius));
    int darkest = 255 * 3, plainDarkest = 255 * 3, whitest = 0;
    for (int dy = -6; dy <= 6; ++dy)
      for (int dx = -6; dx <= 6; ++dx) {
        const std::uint8_t* p = pixelAt(image, cx + dx, cy + dy);
        const std::uint8_t* q = pixelAt(plain, cx + dx, cy + dy);
        if (std::abs(dx) <= 1 && std::abs(dy) <= 1) {
          darkest = std::min(darkest, p[0] + p[1] + p[2]);
          plainDarkest = std::min(plainDarkest, q[0] + q[1] + q[2]);
        }
        whitest = std::max(whitest, int(std::min({p[0], p[1], p[2]})));
      }
    INFO("t = " << t);
    CHECK(darkest < 3 * 50);
    CHECK(plainDarkest > 3 * 50);
    CHECK(whitest > 240);
  }
}

TEST_CASE("renderHeatmap rejects values and meshes it cannot draw", "[heatmap]") {
  const Mesh2 mesh = makeGrid(5, 3, 0.0, 0.0, 2.0, 1.0);
  const Eigen::VectorXd values = Eigen::VectorXd::Zero(mesh.vertexCount());
  const auto location = [](const Mesh2& m, const Eigen::VectorXd& v, const HeatmapOptions& o) {
    try {
      renderHeatmap(m, v, o);
    } catch (const InvalidInput& e) {
      return e.location();
    }
    return std::string("<accepted>");
  };
  CHECK(location(mesh, Eigen::VectorXd::Zero(mesh.vertexCount() - 1), {}) == "values");
  Eigen::VectorXd withNan = values;
  withNan[3] = std::nan("");
  CHECK(location(mesh, withNan, {}) == "values/3");

  Mesh2 flat = mesh;
  flat.vertices.col(1).setZero();
  CHECK(location(flat, values, {}) == "mesh");

  HeatmapOptions emptyRange;
  emptyRange.low = emptyRange.high = 1;
  CHECK(location(mesh, values, emptyRange) == "high");
  HeatmapOptions tiny;
  tiny.width = 8;
  CHECK(location(mesh, values, tiny) == "width");
  HeatmapOptions badMarker;
  badMarker.markers = {{0.5, 0.5}, {std::nan(""), 0.5}};
  CHECK(location(mesh, values, badMarker) == "markers/1");
  HeatmapOptions badSegment;
  badSegment.segments = {{{0.5, 0.5}, {1.0, std::numeric_limits<double>::infinity()}}};
  CHECK(location(mesh, values, badSegment) == "segments/0");
}

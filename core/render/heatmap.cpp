#include "core/render/heatmap.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>
#include <utility>

#include "core/base/errors.h"
#include "core/render/colormap.h"
#include "core/render/raster_support.h"

namespace deform {

namespace {

using raster::allIndices;
using raster::bucketByRow;
using raster::bucketEdgesByRow;
using raster::Capsule;
using raster::edgeFunction;
using raster::forSegmentRow;
using raster::markCapsules;
using raster::paintCapsuleRow;
using raster::RowBuckets;
using raster::uniqueEdges;

/// A colour with straight alpha, channels in [0,1].
struct Rgba {
  float r = 0, g = 0, b = 0, a = 0;
};

/// viridis at t, with the alpha of an opaque colour.
Rgba viridisColour(double t) {
  const std::array<float, 3> c = deform::viridis(t);
  return {c[0], c[1], c[2], 1.0f};
}

/// `top` composited over `bottom` (Porter–Duff "over" on straight alpha).
Rgba over(const Rgba& top, const Rgba& bottom) {
  const float below = bottom.a * (1 - top.a);
  const float a = top.a + below;
  if (a <= 0) return {};
  return {(top.r * top.a + bottom.r * below) / a, (top.g * top.a + bottom.g * below) / a,
          (top.b * top.a + bottom.b * below) / a, a};
}

std::uint8_t toByte(float v) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
}

void setPixel(ImageRgba8& image, int x, int y, const Rgba& c) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
  std::uint8_t* p = &image.pixels[(static_cast<std::size_t>(y) * image.width + x) * 4];
  p[0] = toByte(c.r);
  p[1] = toByte(c.g);
  p[2] = toByte(c.b);
  p[3] = toByte(c.a);
}

// ---------------------------------------------------------------------------
// A 5×7 bitmap font for tick labels: digits, '.', '-' and 'e' (exponents).

/// One glyph: 7 rows top to bottom, bit 4 the leftmost column, `width`
/// columns used.
struct Glyph {
  char character;
  int width;
  std::array<std::uint8_t, 7> rows;
};

constexpr Glyph kGlyphs[] = {
    {'0', 5, {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {'1', 5, {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {'2', 5, {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111}},
    {'3', 5, {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110}},
    {'4', 5, {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010}},
    {'5', 5, {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110}},
    {'6', 5, {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110}},
    {'7', 5, {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000}},
    {'8', 5, {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110}},
    {'9', 5, {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100}},
    {'.', 2, {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11000, 0b11000}},
    {'-', 4, {0b00000, 0b00000, 0b00000, 0b11110, 0b00000, 0b00000, 0b00000}},
    {'e', 5, {0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110}},
};
constexpr int kGlyphHeight = 7;

const Glyph* findGlyph(char c) {
  for (const Glyph& g : kGlyphs)
    if (g.character == c) return &g;
  return nullptr;
}

/// Width in pixels of `text` drawn at `scale` (one blank column between glyphs).
int textWidth(const std::string& text, int scale) {
  int columns = 0;
  for (char c : text)
    if (const Glyph* g = findGlyph(c)) columns += g->width + 1;
  return std::max(0, columns - 1) * scale;
}

/// Draws `text` with its top-left corner at (x, y), each font pixel a
/// scale×scale block; characters without a glyph are skipped.
void drawText(ImageRgba8& image, int x, int y, const std::string& text, int scale,
              const Rgba& colour) {
  for (char c : text) {
    const Glyph* g = findGlyph(c);
    if (!g) continue;
    for (int row = 0; row < kGlyphHeight; ++row)
      for (int col = 0; col < g->width; ++col) {
        if (!(g->rows[row] >> (4 - col) & 1)) continue;
        for (int dy = 0; dy < scale; ++dy)
          for (int dx = 0; dx < scale; ++dx)
            setPixel(image, x + col * scale + dx, y + row * scale + dy, colour);
      }
    x += (g->width + 1) * scale;
  }
}

/// A tick label: `value` rounded to 3 significant digits, without trailing
/// zeros ("0", "0.5", "12.3", "1230"); exponent form ("1.5e-5") outside
/// [1e-3, 1e6).
std::string formatTick(double value) {
  char text[48];
  const double magnitude = std::abs(value);
  if (magnitude >= 1e-3 && magnitude < 1e6) {
    const int exponent = static_cast<int>(std::floor(std::log10(magnitude)));
    const double unit = std::pow(10.0, exponent - 2);
    std::snprintf(text, sizeof text, "%.*f", std::max(0, 2 - exponent),
                  std::round(value / unit) * unit);
  } else if (magnitude == 0) {
    return "0";
  } else {
    std::snprintf(text, sizeof text, "%.2e", value);
  }
  std::string s = text, exponent;
  if (const auto e = s.find('e'); e != std::string::npos) {
    // "e-05" → "e-5", "e+06" → "e6"
    const bool negative = s[e + 1] == '-';
    std::string digits = s.substr(e + 2);
    digits.erase(0, std::min(digits.find_first_not_of('0'), digits.size() - 1));
    exponent = std::string("e") + (negative ? "-" : "") + digits;
    s.erase(e);
  }
  if (s.find('.') != std::string::npos) {
    s.erase(s.find_last_not_of('0') + 1);
    if (s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s + exponent;
}

// ---------------------------------------------------------------------------
// Rasterization.

/// Coverage samples per pixel side: 4×4 = 16 samples per pixel.
constexpr int kSub = 4;
constexpr int kSamples = kSub * kSub;

constexpr int kMinWidth = 64, kMaxWidth = 4096;
/// The picture of the shape is at most this many times as tall as it is wide.
constexpr double kMaxAspect = 3.0;

const Rgba kLineColour{0.08f, 0.08f, 0.10f, 1.0f};
const Rgba kMarkerRing{1.0f, 1.0f, 1.0f, 1.0f};
const Rgba kMarkerDot{0.10f, 0.10f, 0.12f, 1.0f};
const Rgba kLegendBackground{1.0f, 1.0f, 1.0f, 1.0f};
const Rgba kLegendInk{0.15f, 0.15f, 0.15f, 1.0f};
const Rgba kLegendFrame{0.45f, 0.45f, 0.45f, 1.0f};

/// Everything that arrives from outside is checked in release builds.
void validate(const Mesh2& mesh, const Eigen::VectorXd& values, const HeatmapOptions& options) {
  const int vertexCount = mesh.vertexCount();
  if (values.size() != vertexCount)
    throw InvalidInput("values has " + std::to_string(values.size()) + " entries; the mesh has " +
                           std::to_string(vertexCount) + " vertices",
                       "values");
  for (Eigen::Index i = 0; i < values.size(); ++i)
    if (!std::isfinite(values[i]))
      throw InvalidInput("value " + std::to_string(i) + " is not finite",
                         "values/" + std::to_string(i));
  if (options.width < kMinWidth || options.width > kMaxWidth)
    throw InvalidInput("the width must be between " + std::to_string(kMinWidth) + " and " +
                           std::to_string(kMaxWidth) + " pixels",
                       "width");
  if (!std::isfinite(options.low) || !std::isfinite(options.high) || !(options.high > options.low))
    throw InvalidInput("the value range needs finite low < high", "high");
  raster::checkOverlays(options.markers, options.segments);
  raster::checkDrawable(mesh);
}

}  // namespace

namespace {

/// Where the shape and the legend go: the shape fills the width less a
/// margin on each side (room for markers on the outline); the legend strip
/// follows below.
struct HeatmapLayout {
  Eigen::Vector2d lo, hi;
  bool yUp = false;
  int width = 0, fontScale = 1, margin = 0, plotRows = 0;
  double markerRadius = 0, scale = 0, originX = 0;
  int padTop = 0, barHeight = 0, tickLength = 0, labelGap = 0, padBottom = 0, legendRows = 0;

  Eigen::Vector2d toPixel(const Eigen::Vector2d& p) const {
    const double y = yUp ? hi.y() - p.y() : p.y() - lo.y();
    return {originX + (p.x() - lo.x()) * scale, margin + y * scale};
  }
};

HeatmapLayout layoutOf(const Mesh2& mesh, const HeatmapOptions& options) {
  HeatmapLayout l;
  l.width = options.width;
  l.yUp = options.yUp;
  // Bounding box of the drawn (referenced) vertices.
  l.lo = Eigen::Vector2d::Constant(INFINITY);
  l.hi = -l.lo;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d p = mesh.vertices.row(mesh.triangles(t, k)).transpose();
      l.lo = l.lo.cwiseMin(p);
      l.hi = l.hi.cwiseMax(p);
    }
  const Eigen::Vector2d extent = l.hi - l.lo;
  if (!(extent.x() > 0) || !(extent.y() > 0))
    throw InvalidInput("the mesh's bounding box has zero width or height", "mesh");
  const int width = l.width;
  l.fontScale = std::max(1, (width + 200) / 400);
  l.markerRadius = std::max(3.5, 0.011 * width);
  l.margin = std::max({4, static_cast<int>(std::lround(0.03 * width)),
                       static_cast<int>(std::ceil(l.markerRadius)) + 2});
  const double available = width - 2.0 * l.margin;
  l.scale = std::min(available / extent.x(), kMaxAspect * available / extent.y());
  l.originX = l.margin + (available - extent.x() * l.scale) / 2;
  l.plotRows = static_cast<int>(std::ceil(extent.y() * l.scale)) + 2 * l.margin;
  const int fontScale = l.fontScale;
  l.padTop = 6 * fontScale, l.barHeight = 8 * fontScale, l.tickLength = 3 * fontScale,
  l.labelGap = 2 * fontScale, l.padBottom = 5 * fontScale;
  l.legendRows =
      l.padTop + l.barHeight + l.tickLength + l.labelGap + kGlyphHeight * fontScale + l.padBottom;
  return l;
}

/// The wireframe: each edge once, as a thin line faded on dense meshes so
/// that it textures rather than hides the field.
struct HeatmapWire {
  std::vector<std::pair<int, int>> edges;
  double lineAlpha = 0, lineHalfWidth = 0, lineReach = 0;
  RowBuckets rows;
};

HeatmapWire heatmapWire(const Mesh2& mesh, const std::vector<Eigen::Vector2d>& pixel, int width,
                        int plotRows, bool wireframe) {
  HeatmapWire wire;
  wire.lineHalfWidth = std::max(0.5, width / 1600.0);
  wire.lineReach = wire.lineHalfWidth + 0.5;  // no coverage beyond this distance
  if (!wireframe) return wire;
  const auto& edges = wire.edges = uniqueEdges(mesh);
  double totalLength = 0;
  for (const auto& [a, b] : edges) totalLength += (pixel[a] - pixel[b]).norm();
  const double meanLength = totalLength / edges.size();
  wire.lineAlpha = 0.45 * std::clamp(meanLength / 8.0, 0.2, 1.0);
  wire.rows = bucketEdgesByRow(plotRows, edges, pixel, wire.lineReach);
  return wire;
}

/// One row's samples: which are covered, and the value level at each.
struct HeatmapRow {
  std::vector<float> sampleLevel;
  std::vector<std::uint8_t> sampleHit;
  std::vector<Rgba> colour;
  std::vector<float> lineCoverage;
  explicit HeatmapRow(int width)
      : sampleLevel(static_cast<std::size_t>(width) * kSamples),
        sampleHit(static_cast<std::size_t>(width) * kSamples),
        colour(width),
        lineCoverage(width) {}
};

/// Samples triangle t in row j: O(samples in its bounding box).
void sampleTriangleRow(const Mesh2& mesh, const std::vector<Eigen::Vector2d>& pixel,
                       const std::vector<double>& level, int t, int j, int width, HeatmapRow& row) {
  const int ia = mesh.triangles(t, 0), ib = mesh.triangles(t, 1), ic = mesh.triangles(t, 2);
  const Eigen::Vector2d &a = pixel[ia], &b = pixel[ib], &c = pixel[ic];
  const double area2 = edgeFunction(a, b, c);
  if (area2 == 0) return;
  const double left = std::min({a.x(), b.x(), c.x()}), right = std::max({a.x(), b.x(), c.x()});
  const double top = std::min({a.y(), b.y(), c.y()}), bottom = std::max({a.y(), b.y(), c.y()});
  const int i0 = std::max(0, static_cast<int>(std::floor(left)));
  const int i1 = std::min(width - 1, static_cast<int>(std::floor(right)));
  for (int sy = 0; sy < kSub; ++sy) {
    const double y = j + (sy + 0.5) / kSub;
    if (y < top || y > bottom) continue;
    for (int i = i0; i <= i1; ++i)
      for (int sx = 0; sx < kSub; ++sx) {
        const std::size_t s = static_cast<std::size_t>(i) * kSamples + sy * kSub + sx;
        if (row.sampleHit[s]) continue;  // a sample on a shared edge counts once
        const Eigen::Vector2d p(i + (sx + 0.5) / kSub, y);
        // Edge functions of a shared edge are exact negatives in the
        // two triangles, so no sample falls between them.
        const double wa = edgeFunction(p, b, c) / area2;
        const double wb = edgeFunction(p, c, a) / area2;
        const double wc = edgeFunction(p, a, b) / area2;
        if (wa < 0 || wb < 0 || wc < 0) continue;
        row.sampleHit[s] = 1;
        row.sampleLevel[s] = static_cast<float>(wa * level[ia] + wb * level[ib] + wc * level[ic]);
      }
  }
}

/// Coverage-weighted colour: the mean colour of the covered samples, alpha
/// the covered fraction (anti-aliased outline).
void resolveCoverage(int width, HeatmapRow& row) {
  for (int i = 0; i < width; ++i) {
    Rgba sum;
    int hits = 0;
    for (int s = i * kSamples; s < (i + 1) * kSamples; ++s) {
      if (!row.sampleHit[s]) continue;
      const Rgba c = viridisColour(row.sampleLevel[s]);
      sum.r += c.r;
      sum.g += c.g;
      sum.b += c.b;
      ++hits;
    }
    row.colour[i] =
        hits ? Rgba{sum.r / hits, sum.g / hits, sum.b / hits, static_cast<float>(hits) / kSamples}
             : Rgba{};
  }
}

/// Lines are drawn only on the shape: they darken its colour and leave its
/// alpha (and the outline's smoothness) alone.
void drawWireRow(const HeatmapWire& wire, const std::vector<Eigen::Vector2d>& pixel, int j,
                 int width, HeatmapRow& row) {
  auto& lineCoverage = row.lineCoverage;
  std::fill(lineCoverage.begin(), lineCoverage.end(), 0.0f);
  for (int k = wire.rows.start[j]; k < wire.rows.start[j + 1]; ++k)
    forSegmentRow(pixel[wire.edges[wire.rows.items[k]].first],
                  pixel[wire.edges[wire.rows.items[k]].second], j + 0.5, wire.lineReach, width,
                  [&](int i, double d) {
                    const float coverage =
                        static_cast<float>(std::clamp(wire.lineHalfWidth + 0.5 - d, 0.0, 1.0));
                    lineCoverage[i] = std::max(lineCoverage[i], coverage);
                  });
  for (int i = 0; i < width; ++i) {
    Rgba& c = row.colour[i];
    const float w = static_cast<float>(wire.lineAlpha) * lineCoverage[i];
    if (w <= 0 || c.a <= 0) continue;
    c.r += w * (kLineColour.r - c.r);
    c.g += w * (kLineColour.g - c.g);
    c.b += w * (kLineColour.b - c.b);
  }
}

/// The legend: an opaque strip with the colour bar, ticks at low, middle and
/// high, and their values.
void drawLegend(const HeatmapLayout& l, const HeatmapOptions& options, ImageRgba8& image) {
  const int width = l.width, margin = l.margin, fontScale = l.fontScale;
  for (int y = l.plotRows; y < image.height; ++y)
    for (int x = 0; x < width; ++x) setPixel(image, x, y, kLegendBackground);
  const std::array<std::string, 3> labels = {formatTick(options.low),
                                             formatTick((options.low + options.high) / 2),
                                             formatTick(options.high)};
  // The bar is inset so that the end labels centre on its ends.
  int barLeft = std::max(margin, textWidth(labels[0], fontScale) / 2 + 2);
  int barRight = width - std::max(margin, textWidth(labels[2], fontScale) / 2 + 2);
  if (barRight - barLeft < width / 4) {
    barLeft = margin;
    barRight = width - margin;
  }
  const int barTop = l.plotRows + l.padTop, barHeight = l.barHeight;
  for (int x = barLeft - 1; x <= barRight; ++x) {
    setPixel(image, x, barTop - 1, kLegendFrame);
    setPixel(image, x, barTop + barHeight, kLegendFrame);
  }
  for (int y = barTop; y < barTop + barHeight; ++y) {
    setPixel(image, barLeft - 1, y, kLegendFrame);
    setPixel(image, barRight, y, kLegendFrame);
    for (int x = barLeft; x < barRight; ++x)
      setPixel(image, x, y, viridisColour((x + 0.5 - barLeft) / (barRight - barLeft)));
  }
  const std::array<int, 3> tickX = {barLeft - 1, (barLeft + barRight) / 2, barRight};
  const int tickWidth = std::max(1, fontScale - 1);
  const int labelTop = barTop + barHeight + l.tickLength + l.labelGap;
  for (int k = 0; k < 3; ++k) {
    for (int y = barTop + barHeight; y < barTop + barHeight + l.tickLength; ++y)
      for (int dx = 0; dx < tickWidth; ++dx)
        setPixel(image, tickX[k] - tickWidth / 2 + dx, y, kLegendInk);
    const int w = textWidth(labels[k], fontScale);
    const int x = std::clamp(tickX[k] - w / 2, 1, std::max(1, width - 1 - w));
    drawText(image, x, labelTop, labels[k], fontScale, kLegendInk);
  }
}

}  // namespace

ImageRgba8 renderHeatmap(const Mesh2& mesh, const Eigen::VectorXd& values,
                         const HeatmapOptions& options) {
  validate(mesh, values, options);
  const HeatmapLayout layout = layoutOf(mesh, options);
  const int width = layout.width, plotRows = layout.plotRows;
  ImageRgba8 image;
  image.width = width;
  image.height = plotRows + layout.legendRows;
  image.pixels.assign(static_cast<std::size_t>(image.width) * image.height * 4, 0);

  const int vertexCount = mesh.vertexCount();
  std::vector<Eigen::Vector2d> pixel(vertexCount);
  std::vector<double> level(vertexCount);  // values mapped to [0,1] (unclamped)
  for (int v = 0; v < vertexCount; ++v) {
    pixel[v] = layout.toPixel(mesh.vertices.row(v).transpose());
    level[v] = (values[v] - options.low) / (options.high - options.low);
  }
  const RowBuckets triangleRows =
      bucketByRow(plotRows, allIndices(mesh.triangleCount()), [&](int t) {
        double top = INFINITY, bottom = -INFINITY;
        for (int k = 0; k < 3; ++k) {
          top = std::min(top, pixel[mesh.triangles(t, k)].y());
          bottom = std::max(bottom, pixel[mesh.triangles(t, k)].y());
        }
        return std::pair<int, int>(static_cast<int>(std::floor(top)),
                                   static_cast<int>(std::floor(bottom)));
      });
  const HeatmapWire wire = heatmapWire(mesh, pixel, width, plotRows, options.wireframe);
  std::vector<Eigen::Vector2d> markers;
  for (const Eigen::Vector2d& m : options.markers) markers.push_back(layout.toPixel(m));
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
  for (const auto& [from, to] : options.segments)
    segments.emplace_back(layout.toPixel(from), layout.toPixel(to));
  const std::vector<Capsule> capsules = markCapsules(markers, segments, layout.markerRadius);

  // The shape, row by row, rows in parallel.
#pragma omp parallel
  {
    HeatmapRow row(width);
#pragma omp for schedule(dynamic, 4)
    for (int j = 0; j < plotRows; ++j) {
      std::fill(row.sampleHit.begin(), row.sampleHit.end(), 0);
      for (int k = triangleRows.start[j]; k < triangleRows.start[j + 1]; ++k)
        sampleTriangleRow(mesh, pixel, level, triangleRows.items[k], j, width, row);
      resolveCoverage(width, row);
      if (options.wireframe) drawWireRow(wire, pixel, j, width, row);
      // Segments, then markers: a dark core in a white casing.
      for (const Capsule& c : capsules)
        paintCapsuleRow(c, j, width, [&](int i, float casing, float core) {
          Rgba ring = kMarkerRing, dot = kMarkerDot;
          ring.a = casing;
          dot.a = core;
          row.colour[i] = over(dot, over(ring, row.colour[i]));
        });
      for (int i = 0; i < width; ++i) setPixel(image, i, j, row.colour[i]);
    }
  }
  drawLegend(layout, options, image);
  return image;
}

}  // namespace deform

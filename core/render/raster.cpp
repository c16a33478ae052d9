#include "core/render/raster.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>
#include <utility>

#include "core/base/errors.h"
#include "core/render/colormap.h"
#include "core/render/raster_support.h"

namespace deform {

namespace {

using raster::bucketByRow;
using raster::edgeFunction;
using raster::RowBuckets;

/// A premultiplied colour, channels in [0,1].
struct Premul {
  float r = 0, g = 0, b = 0, a = 0;
};

/// `top` over `bottom`, both premultiplied (Porter–Duff).
inline Premul over(const Premul& top, const Premul& bottom) {
  const float k = 1 - top.a;
  return {top.r + k * bottom.r, top.g + k * bottom.g, top.b + k * bottom.b, top.a + k * bottom.a};
}

inline Premul premultiplied(const std::array<std::uint8_t, 4>& c) {
  const float a = c[3] / 255.0f;
  return {a * c[0] / 255.0f, a * c[1] / 255.0f, a * c[2] / 255.0f, a};
}

inline std::uint8_t toByte(float v) {
  // Round half up; lround is a library call and shows in profiles.
  return static_cast<std::uint8_t>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
}

/// Coverage samples per pixel side (4×4 = 16 per pixel, one bit each of a
/// 16-bit mask), at offsets (k + 0.5)/4 within the pixel.
constexpr int kSub = 4;
constexpr int kSamples = kSub * kSub;
constexpr std::uint32_t kFullMask = (1u << kSamples) - 1;
/// Largest distance of a sample from its pixel's centre along an axis.
constexpr double kSampleReach = 0.5 - 0.5 / kSub;

/// Whether a sample exactly on the edge q→r belongs to the triangle on its
/// left. The rule is antisymmetric (r→q gives the opposite), so a sample on a
/// shared edge is drawn once.
inline bool ownsEdge(const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
  const double dy = r.y() - q.y();
  return dy > 0 || (dy == 0 && r.x() > q.x());
}

/// A triangle prepared for drawing: output-pixel corners (counter-clockwise
/// in the edge-function sense), the affine map from output pixels to
/// texture coordinates, and the edge functions as linear forms for the
/// conservative whole-pixel tests.
struct Prepared {
  Eigen::Vector2d p[3];
  bool owns[3];                // ownsEdge of edge k (from p[k+1] to p[k+2])
  double ea[3], eb[3], ec[3];  // edge k ≈ ea·x + eb·y + ec
  double
      reach[3];  // bound of |edge k − its value at a pixel centre| over the samples, plus rounding
  double u0, ux, uy, v0, vx, vy;  // texture coordinate at output pixel (x, y)
  double w0, wx, wy;              // vertexValues at output pixel (x, y)
  double top, bottom;
  bool drawn;
};

/// Bilinear premultiplied read of a straight-alpha texture at texture
/// coordinate (u, v), texel centres at half-integers, clamped at the border.
inline Premul sampleTexture(const ImageRgba8& texture, double u, double v) {
  const int w = texture.width, h = texture.height;
  // Clamped first, so that the integer conversion cannot overflow.
  const float x = static_cast<float>(std::clamp(u - 0.5, -1.0, static_cast<double>(w)));
  const float y = static_cast<float>(std::clamp(v - 0.5, -1.0, static_cast<double>(h)));
  const int xf = static_cast<int>(std::floor(x)), yf = static_cast<int>(std::floor(y));
  const float fx = x - xf, fy = y - yf;
  const int xa = std::clamp(xf, 0, w - 1), xb = std::clamp(xf + 1, 0, w - 1);
  const int ya = std::clamp(yf, 0, h - 1), yb = std::clamp(yf + 1, 0, h - 1);
  const std::uint8_t* row0 = &texture.pixels[static_cast<std::size_t>(ya) * w * 4];
  const std::uint8_t* row1 = &texture.pixels[static_cast<std::size_t>(yb) * w * 4];
  const std::uint8_t* taps[4] = {row0 + xa * 4, row0 + xb * 4, row1 + xa * 4, row1 + xb * 4};
  const float weights[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
  float r = 0, g = 0, b = 0, a = 0;
  for (int k = 0; k < 4; ++k) {
    const float wa = weights[k] * taps[k][3];
    r += wa * taps[k][0];
    g += wa * taps[k][1];
    b += wa * taps[k][2];
    a += wa;
  }
  constexpr float kByte2 = 1.0f / (255.0f * 255.0f);
  return {r * kByte2, g * kByte2, b * kByte2, a * (1.0f / 255.0f)};
}

/// Everything that arrives from outside is checked in release builds.
void validate(const Mesh2& rest, const Eigen::MatrixX2d& pose, const ImageRgba8* texture,
              const RenderOptions& options) {
  const int vertexCount = rest.vertexCount();
  if (pose.rows() != vertexCount)
    throw InvalidInput("the pose has " + std::to_string(pose.rows()) + " rows; the mesh has " +
                           std::to_string(vertexCount) + " vertices",
                       "pose");
  for (int v = 0; v < vertexCount; ++v)
    if (!pose.row(v).allFinite())
      throw InvalidInput("pose position " + std::to_string(v) + " is not finite",
                         "pose/" + std::to_string(v));
  raster::checkDrawable(rest);
  if (texture) {
    if (texture->width <= 0 || texture->height <= 0 ||
        texture->pixels.size() != 4ull * texture->width * texture->height)
      throw InvalidInput("the texture is empty or its pixels do not match its size", "texture");
  }
  const Viewport& view = options.viewport;
  if (view.kind == Viewport::Kind::Source && !texture)
    throw InvalidInput("the source viewport needs a texture", "viewport");
  if (view.kind == Viewport::Kind::Box &&
      !(std::isfinite(view.x0) && std::isfinite(view.y0) && std::isfinite(view.x1) &&
        std::isfinite(view.y1) && view.x1 > view.x0 && view.y1 > view.y0))
    throw InvalidInput("the viewport box needs finite x0 < x1 and y0 < y1", "viewport");
  if (options.width < 0 || options.width > kMaxRenderSide)
    throw InvalidInput("the width must be between 0 and " + std::to_string(kMaxRenderSide),
                       "width");
  if (options.height < 0 || options.height > kMaxRenderSide)
    throw InvalidInput("the height must be between 0 and " + std::to_string(kMaxRenderSide),
                       "height");
  if (options.triangleDepth) {
    const Eigen::VectorXd& depth = *options.triangleDepth;
    if (depth.size() != rest.triangleCount())
      throw InvalidInput("triangleDepth has " + std::to_string(depth.size()) +
                             " entries; the mesh has " + std::to_string(rest.triangleCount()) +
                             " triangles",
                         "triangleDepth");
    for (Eigen::Index t = 0; t < depth.size(); ++t)
      if (!std::isfinite(depth[t]))
        throw InvalidInput("depth " + std::to_string(t) + " is not finite",
                           "triangleDepth/" + std::to_string(t));
  }
  if (options.vertexValues) {
    const Eigen::VectorXd& values = *options.vertexValues;
    if (values.size() != vertexCount)
      throw InvalidInput("vertexValues has " + std::to_string(values.size()) +
                             " entries; the mesh has " + std::to_string(vertexCount) + " vertices",
                         "vertexValues");
    for (Eigen::Index v = 0; v < values.size(); ++v)
      if (!std::isfinite(values[v]))
        throw InvalidInput("value " + std::to_string(v) + " is not finite",
                           "vertexValues/" + std::to_string(v));
  }
  if (!(options.valueOpacity >= 0 && options.valueOpacity <= 1))
    throw InvalidInput("valueOpacity must be in [0, 1]", "valueOpacity");
  raster::checkOverlays(options.markers, options.segments);
}

/// An output size checked against the limit.
int checkedSide(double side, const char* name) {
  if (!(side >= 0.5) || side > kMaxRenderSide)
    throw InvalidInput(std::string("the derived ") + name + " is out of range (1 to " +
                           std::to_string(kMaxRenderSide) + "); give the size explicitly",
                       name);
  return std::max(1, static_cast<int>(std::lround(side)));
}

const Premul kLineColour{0.08f * 0.7f, 0.08f * 0.7f, 0.10f * 0.7f, 0.7f};
const Premul kMarkerRing{1.0f, 1.0f, 1.0f, 1.0f};
const Premul kMarkerDot{0.10f, 0.10f, 0.12f, 1.0f};

}  // namespace

namespace {

/// The rectangle of the pose plane shown, and the picture's size.
struct Frame {
  double x0, y0, x1, y1;
  int width, height;
  Eigen::Vector2d toPixel(const Eigen::Vector2d& p) const {
    return {(p.x() - x0) * (width / (x1 - x0)), (p.y() - y0) * (height / (y1 - y0))};
  }
};

Frame frameOf(const Mesh2& rest, const Eigen::MatrixX2d& pose, const ImageRgba8* texture,
              const RenderOptions& options) {
  Frame f;
  double &x0 = f.x0, &y0 = f.y0, &x1 = f.x1, &y1 = f.y1;
  const Viewport& view = options.viewport;
  if (view.kind == Viewport::Kind::Box) {
    x0 = view.x0, y0 = view.y0, x1 = view.x1, y1 = view.y1;
  } else if (view.kind == Viewport::Kind::Source) {
    x0 = 0, y0 = 0, x1 = texture->width, y1 = texture->height;
  } else {
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
    for (int t = 0; t < rest.triangleCount(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector2d p = pose.row(rest.triangles(t, k)).transpose();
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
    const Eigen::Vector2d extent = hi - lo;
    if (!(extent.x() > 0) || !(extent.y() > 0))
      throw InvalidInput("the deformed shape has zero width or height", "viewport");
    const double margin = 0.03 * extent.maxCoeff();
    x0 = lo.x() - margin, y0 = lo.y() - margin, x1 = hi.x() + margin, y1 = hi.y() + margin;
  }
  int width = options.width, height = options.height;
  if (width == 0 && height == 0) {
    if (view.kind == Viewport::Kind::Source) {
      width = texture->width;
      height = texture->height;
    } else {
      width = checkedSide(std::ceil(x1 - x0), "width");
      height = checkedSide(std::ceil(y1 - y0), "height");
    }
  } else if (width == 0) {
    width = checkedSide(height * (x1 - x0) / (y1 - y0), "width");
  } else if (height == 0) {
    height = checkedSide(width * (y1 - y0) / (x1 - x0), "height");
  } else if (view.kind == Viewport::Kind::Fit) {
    // Widen the fitted rectangle to the output's aspect ratio, centred.
    const double sx = (x1 - x0) / width, sy = (y1 - y0) / height;
    if (sx > sy) {
      const double grow = (sx * height - (y1 - y0)) / 2;
      y0 -= grow, y1 += grow;
    } else {
      const double grow = (sy * width - (x1 - x0)) / 2;
      x0 -= grow, x1 += grow;
    }
  }
  f.width = width;
  f.height = height;
  return f;
}

/// Edge functions, sample reaches and the interpolated attributes of each
/// triangle in output pixels.
std::vector<Prepared> prepareTriangles(const Mesh2& rest, const std::vector<Eigen::Vector2d>& pixel,
                                       const RenderOptions& options, int width, int height) {
  const int triangleCount = rest.triangleCount();
  std::vector<Prepared> prepared(triangleCount);
  for (int t = 0; t < triangleCount; ++t) {
    Prepared& tri = prepared[t];
    int idx[3] = {rest.triangles(t, 0), rest.triangles(t, 1), rest.triangles(t, 2)};
    double area2 = edgeFunction(pixel[idx[0]], pixel[idx[1]], pixel[idx[2]]);
    if (area2 < 0) {
      // A clockwise (mirrored or folded-over) triangle is drawn all the same.
      std::swap(idx[1], idx[2]);
      area2 = -area2;
    }
    tri.drawn = area2 > 0;
    if (!tri.drawn) continue;
    for (int k = 0; k < 3; ++k) tri.p[k] = pixel[idx[k]];
    tri.top = std::min({tri.p[0].y(), tri.p[1].y(), tri.p[2].y()});
    tri.bottom = std::max({tri.p[0].y(), tri.p[1].y(), tri.p[2].y()});
    double u0 = 0, ux = 0, uy = 0, v0 = 0, vx = 0, vy = 0, w0 = 0, wx = 0, wy = 0;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d& q = tri.p[(k + 1) % 3];
      const Eigen::Vector2d& r = tri.p[(k + 2) % 3];
      // edgeFunction(p, q, r) as a linear form in p.
      tri.ea[k] = q.y() - r.y();
      tri.eb[k] = r.x() - q.x();
      tri.ec[k] = q.x() * r.y() - q.y() * r.x();
      tri.reach[k] = kSampleReach * (std::abs(tri.ea[k]) + std::abs(tri.eb[k])) +
                     1e-9 * (std::abs(tri.ec[k]) +
                             (std::abs(tri.ea[k]) + std::abs(tri.eb[k])) * (width + height + 1.0));
      tri.owns[k] = ownsEdge(q, r);
      const double u = rest.vertices(idx[k], 0), v = rest.vertices(idx[k], 1);
      u0 += tri.ec[k] * u / area2, ux += tri.ea[k] * u / area2, uy += tri.eb[k] * u / area2;
      v0 += tri.ec[k] * v / area2, vx += tri.ea[k] * v / area2, vy += tri.eb[k] * v / area2;
      if (options.vertexValues) {
        const double w = (*options.vertexValues)[idx[k]];
        w0 += tri.ec[k] * w / area2, wx += tri.ea[k] * w / area2, wy += tri.eb[k] * w / area2;
      }
    }
    tri.u0 = u0, tri.ux = ux, tri.uy = uy, tri.v0 = v0, tri.vx = vx, tri.vy = vy;
    tri.w0 = w0, tri.wx = wx, tri.wy = wy;
  }
  return prepared;
}

/// The wireframe's edges, each once, bucketed by the rows they cross.
struct WireEdges {
  static constexpr double kLineHalfWidth = 0.5, kLineReach = kLineHalfWidth + 0.5;
  std::vector<std::pair<int, int>> edges;
  RowBuckets rows;
};

WireEdges wireEdges(const Mesh2& rest, const std::vector<Eigen::Vector2d>& pixel, int height) {
  WireEdges wire;
  wire.edges = raster::uniqueEdges(rest);
  wire.rows = raster::bucketEdgesByRow(height, wire.edges, pixel, WireEdges::kLineReach);
  return wire;
}

/// One output row being drawn. A pixel is either uniform (all its samples
/// equal `colour[i]`) or split into per-sample colours, once a triangle
/// covers only part of it.
struct RowCanvas {
  std::vector<Premul> colour;
  std::vector<std::uint8_t> split;
  std::vector<Premul> samples;
  std::vector<float> lineCoverage;
  RowCanvas(int width, bool wireframe)
      : colour(width),
        split(width),
        samples(static_cast<std::size_t>(width) * kSamples),
        lineCoverage(wireframe ? width : 0) {}

  /// Composites `c` over the samples of pixel i in `mask`.
  void paint(int i, std::uint32_t mask, const Premul& c) {
    Premul* pixelSamples = &samples[static_cast<std::size_t>(i) * kSamples];
    if (mask == kFullMask && !split[i]) {
      colour[i] = over(c, colour[i]);
    } else {
      if (!split[i]) {
        std::fill(pixelSamples, pixelSamples + kSamples, colour[i]);
        split[i] = 1;
      }
      for (int s = 0; s < kSamples; ++s)
        if (mask >> s & 1) pixelSamples[s] = over(c, pixelSamples[s]);
    }
  }

  /// The mean of each split pixel's samples.
  void resolve() {
    for (std::size_t i = 0; i < colour.size(); ++i) {
      if (!split[i]) continue;
      const Premul* pixelSamples = &samples[i * kSamples];
      Premul sum;
      for (int s = 0; s < kSamples; ++s) {
        sum.r += pixelSamples[s].r;
        sum.g += pixelSamples[s].g;
        sum.b += pixelSamples[s].b;
        sum.a += pixelSamples[s].a;
      }
      colour[i] = {sum.r / kSamples, sum.g / kSamples, sum.b / kSamples, sum.a / kSamples};
    }
  }
};

/// The columns of `tri` within row j's sample band (its edges clipped to the
/// band), widened by a pixel; false when it has none.
bool bandColumns(const Prepared& tri, double sampleTop, double sampleBottom, int width, int& i0,
                 int& i1) {
  double left = INFINITY, right = -INFINITY;
  for (int e = 0; e < 3; ++e) {
    const Eigen::Vector2d& a = tri.p[e];
    const Eigen::Vector2d& b = tri.p[(e + 1) % 3];
    double ta = 0, tb = 1;
    const double dy = b.y() - a.y();
    if (dy != 0) {
      double s0 = (sampleTop - a.y()) / dy, s1 = (sampleBottom - a.y()) / dy;
      if (s0 > s1) std::swap(s0, s1);
      ta = std::max(ta, s0);
      tb = std::min(tb, s1);
    } else if (a.y() < sampleTop || a.y() > sampleBottom) {
      continue;
    }
    if (ta > tb) continue;
    const double xa = a.x() + ta * (b.x() - a.x()), xb = a.x() + tb * (b.x() - a.x());
    left = std::min({left, xa, xb});
    right = std::max({right, xa, xb});
  }
  if (!(left <= right)) return false;
  i0 = std::max(0, static_cast<int>(std::floor(left - 0.5)) - 1);
  i1 = std::min(width - 1, static_cast<int>(std::floor(right)) + 1);
  return true;
}

/// Near an edge: every sample of pixel (i, j) tested exactly. Only the edges
/// near the pixel can exclude a sample: one the whole pixel is inside of by
/// more than its samples' reach cannot, so it is not evaluated. Each near
/// edge is evaluated exactly (edgeFunction), so that a sample on an edge
/// shared by two triangles belongs to exactly one of them.
std::uint32_t edgeSampleMask(const Prepared& tri, const bool near[3], int i, int j) {
  std::uint32_t mask = kFullMask;
  for (int e = 0; e < 3; ++e) {
    if (!near[e]) continue;
    const Eigen::Vector2d& q = tri.p[(e + 1) % 3];
    const Eigen::Vector2d& r = tri.p[(e + 2) % 3];
    std::uint32_t edgeMask = 0;
    for (int sy = 0; sy < kSub; ++sy)
      for (int sx = 0; sx < kSub; ++sx) {
        const Eigen::Vector2d p(i + (sx + 0.5) / kSub, j + (sy + 0.5) / kSub);
        const double w = edgeFunction(p, q, r);
        if (w > 0 || (w == 0 && tri.owns[e])) edgeMask |= 1u << (sy * kSub + sx);
      }
    mask &= edgeMask;
  }
  return mask;
}

/// The nearest point of the triangle to a pixel centre outside it.
Eigen::Vector2d nearestOnTriangle(const Prepared& tri, const Eigen::Vector2d& centre) {
  Eigen::Vector2d read = centre;
  double best = INFINITY;
  for (int e = 0; e < 3; ++e) {
    const Eigen::Vector2d& a = tri.p[(e + 1) % 3];
    const Eigen::Vector2d& b = tri.p[(e + 2) % 3];
    const Eigen::Vector2d d = b - a;
    const double s = std::clamp((centre - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
    const Eigen::Vector2d q = a + s * d;
    const double distance2 = (q - centre).squaredNorm();
    if (distance2 < best) best = distance2, read = q;
  }
  return read;
}

/// What fills the triangles: the texture or a flat colour, with the values'
/// colour map mixed in.
struct Shading {
  const ImageRgba8* texture;
  const RenderOptions& options;
  Premul flat;
  float valueOpacity;

  Premul at(const Prepared& tri, const Eigen::Vector2d& read) const {
    Premul c = texture ? sampleTexture(*texture, tri.u0 + tri.ux * read.x() + tri.uy * read.y(),
                                       tri.v0 + tri.vx * read.x() + tri.vy * read.y())
                       : flat;
    if (options.vertexValues) {
      // The colour map mixed into the shape's colour, keeping its alpha.
      const std::array<float, 3> m = viridis(tri.w0 + tri.wx * read.x() + tri.wy * read.y());
      const float k = valueOpacity * c.a;
      c = {c.r * (1 - valueOpacity) + k * m[0], c.g * (1 - valueOpacity) + k * m[1],
           c.b * (1 - valueOpacity) + k * m[2], c.a};
    }
    return c;
  }
};

/// Draws the part of `tri` in row j.
void drawTriangleRow(const Prepared& tri, int j, int width, const Shading& shading,
                     RowCanvas& row) {
  const double sampleTop = j + 0.5 / kSub, sampleBottom = j + 1 - 0.5 / kSub;
  const double yc = j + 0.5;
  if (tri.bottom < sampleTop || tri.top > sampleBottom) return;
  int i0, i1;
  if (!bandColumns(tri, sampleTop, sampleBottom, width, i0, i1)) return;
  double rowValue[3];  // edge functions at this row's pixel centres, less ea·x
  for (int e = 0; e < 3; ++e) rowValue[e] = tri.eb[e] * yc + tri.ec[e];
  for (int i = i0; i <= i1; ++i) {
    const double xc = i + 0.5;
    bool inside = true, outside = false;
    bool near[3];  // the samples may fall on either side of edge e
    for (int e = 0; e < 3; ++e) {
      const double value = tri.ea[e] * xc + rowValue[e];
      outside = outside || value < -tri.reach[e];
      near[e] = !(value > tri.reach[e]);
      inside = inside && !near[e];
    }
    if (outside) continue;
    std::uint32_t mask = kFullMask;
    Eigen::Vector2d read(xc, yc);  // where the triangle's colour is read
    if (!inside) {
      mask = edgeSampleMask(tri, near, i, j);
      if (!mask) continue;
      // The colour is read at the pixel centre, or at the nearest point
      // of the triangle when the centre lies outside it: the texture
      // coordinate then stays within the triangle's rest image (no
      // extrapolation past a silhouette or a fold), while pixels that an
      // interior edge splits read both sides at (nearly) the same point.
      bool centreInside = true;
      for (int e = 0; e < 3; ++e) centreInside = centreInside && tri.ea[e] * xc + rowValue[e] >= 0;
      if (!centreInside) read = nearestOnTriangle(tri, Eigen::Vector2d(xc, yc));
    }
    row.paint(i, mask, shading.at(tri, read));
  }
}

/// The wireframe's lines of about one pixel in row j.
void drawWireRow(const WireEdges& wire, const std::vector<Eigen::Vector2d>& pixel, int j, int width,
                 RowCanvas& row) {
  constexpr double kLineReach = WireEdges::kLineReach;
  const double yc = j + 0.5;
  std::fill(row.lineCoverage.begin(), row.lineCoverage.end(), 0.0f);
  for (int k = wire.rows.start[j]; k < wire.rows.start[j + 1]; ++k)
    raster::forSegmentRow(
        pixel[wire.edges[wire.rows.items[k]].first], pixel[wire.edges[wire.rows.items[k]].second],
        yc, kLineReach, width, [&](int i, double d) {
          row.lineCoverage[i] = std::max(row.lineCoverage[i],
                                         static_cast<float>(std::clamp(kLineReach - d, 0.0, 1.0)));
        });
  for (int i = 0; i < width; ++i) {
    const float w = row.lineCoverage[i];
    if (w <= 0) continue;
    row.colour[i] =
        over({w * kLineColour.r, w * kLineColour.g, w * kLineColour.b, w * kLineColour.a},
             row.colour[i]);
  }
}

/// Row j's colours back to straight alpha, into the picture.
void writeRow(const RowCanvas& row, int j, ImageRgba8& image) {
  const int width = image.width;
  std::uint8_t* out = &image.pixels[static_cast<std::size_t>(j) * width * 4];
  for (int i = 0; i < width; ++i, out += 4) {
    const Premul& c = row.colour[i];
    const std::uint8_t alpha = toByte(c.a);
    if (alpha == 0) {
      out[0] = out[1] = out[2] = out[3] = 0;
      continue;
    }
    const float inverse = 1.0f / c.a;
    out[0] = toByte(c.r * inverse);
    out[1] = toByte(c.g * inverse);
    out[2] = toByte(c.b * inverse);
    out[3] = alpha;
  }
}

}  // namespace

ImageRgba8 renderTextured(const Mesh2& rest, const Eigen::MatrixX2d& pose,
                          const ImageRgba8* texture, const RenderOptions& options) {
  validate(rest, pose, texture, options);
  const int triangleCount = rest.triangleCount();
  const Frame frame = frameOf(rest, pose, texture, options);
  const int width = frame.width, height = frame.height;
  std::vector<Eigen::Vector2d> pixel(rest.vertexCount());
  for (int v = 0; v < rest.vertexCount(); ++v) pixel[v] = frame.toPixel(pose.row(v).transpose());

  // Triangles in drawing order: depth ascending, then index (a strict total
  // order, so the picture is the same on every run).
  std::vector<int> order(triangleCount);
  std::iota(order.begin(), order.end(), 0);
  if (options.triangleDepth) {
    const Eigen::VectorXd& depth = *options.triangleDepth;
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return depth[a] < depth[b]; });
  }
  const std::vector<Prepared> prepared = prepareTriangles(rest, pixel, options, width, height);
  const RowBuckets triangleRows = bucketByRow(height, order, [&](int t) {
    if (!prepared[t].drawn) return std::pair<int, int>(0, -1);
    return std::pair<int, int>(static_cast<int>(std::floor(prepared[t].top)),
                               static_cast<int>(std::floor(prepared[t].bottom)));
  });

  // Overlays: each edge once, then segments and markers.
  const WireEdges wire = options.wireframe ? wireEdges(rest, pixel, height) : WireEdges{};
  const double markerRadius = std::max(3.5, 0.011 * std::max(width, height));
  std::vector<Eigen::Vector2d> markers;
  for (const Eigen::Vector2d& m : options.markers) markers.push_back(frame.toPixel(m));
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
  for (const auto& [from, to] : options.segments)
    segments.emplace_back(frame.toPixel(from), frame.toPixel(to));
  const std::vector<raster::Capsule> capsules =
      raster::markCapsules(markers, segments, markerRadius);

  const Premul background = premultiplied(options.background);
  const Shading shading{texture, options, premultiplied(options.flatColor),
                        static_cast<float>(options.valueOpacity)};
  ImageRgba8 image;
  image.width = width;
  image.height = height;
  image.pixels.resize(static_cast<std::size_t>(width) * height * 4);

#pragma omp parallel
  {
    RowCanvas row(width, options.wireframe);
#pragma omp for schedule(dynamic, 4)
    for (int j = 0; j < height; ++j) {
      std::fill(row.colour.begin(), row.colour.end(), background);
      std::fill(row.split.begin(), row.split.end(), 0);
      for (int k = triangleRows.start[j]; k < triangleRows.start[j + 1]; ++k)
        drawTriangleRow(prepared[triangleRows.items[k]], j, width, shading, row);
      row.resolve();
      if (options.wireframe) drawWireRow(wire, pixel, j, width, row);
      // Segments, then markers: a dark core in a white casing.
      for (const raster::Capsule& c : capsules)
        raster::paintCapsuleRow(c, j, width, [&](int i, float casing, float core) {
          row.colour[i] =
              over({casing * kMarkerRing.r, casing * kMarkerRing.g, casing * kMarkerRing.b, casing},
                   row.colour[i]);
          row.colour[i] = over(
              {core * kMarkerDot.r, core * kMarkerDot.g, core * kMarkerDot.b, core}, row.colour[i]);
        });
      writeRow(row, j, image);
    }
  }
  return image;
}

}  // namespace deform

#include "core/cutout/cutout.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>

#include "core/base/errors.h"

namespace deform {

namespace {

constexpr double kPi = 3.14159265358979323846;
/// Convex corners of the region sharper than this are cut (see traceOutlines):
/// a mesher cannot keep its minimum angle above a corner's own angle.
constexpr double kSharpCornerRadians = kPi / 3;
/// Crossings are kept this far (in cell-edge fractions) from the samples, so
/// that rings never share a point even where a sample sits exactly on the
/// iso level.
constexpr double kCrossingMargin = 1e-3;

using Vec2 = Eigen::Vector2d;

double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// The coverage field on a grid of pixel centres framed by `pad` empty
/// samples, and the level that separates inside (value ≥ iso) from outside.
struct Field {
  int width = 0, height = 0, pad = 0;
  std::vector<double> values;
  double iso = 0.5;

  double at(int i, int j) const { return values[std::size_t(j) * width + i]; }
  bool inside(int i, int j) const { return at(i, j) >= iso; }
  Vec2 position(int i, int j) const { return {i - pad + 0.5, j - pad + 0.5}; }
};

void checkOptions(const ImageRgba8& image, const CutoutOptions& o) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != std::size_t(image.width) * image.height * 4)
    throw InvalidInput("image is empty or its pixel buffer does not match its size", "image");
  auto check = [](bool ok, const char* name, const std::string& what) {
    if (!ok) throw InvalidInput(std::string(name) + " must be " + what, name);
  };
  check(std::isfinite(o.alphaThreshold) && o.alphaThreshold > 0 && o.alphaThreshold <= 1,
        "alphaThreshold", "in (0, 1]");
  check(std::isfinite(o.colorTolerance) && o.colorTolerance >= 0 && o.colorTolerance < 1,
        "colorTolerance", "in [0, 1)");
  check(std::isfinite(o.minSpeckArea) && o.minSpeckArea >= 0, "minSpeckArea", "finite and >= 0");
  check(std::isfinite(o.simplifyTolerance) && o.simplifyTolerance >= 0, "simplifyTolerance",
        "finite and >= 0");
  check(std::isfinite(o.expand) && o.expand >= 0 && o.expand <= 64, "expand", "in [0, 64]");
}

/// Per-channel median of the outermost pixels: the background of an opaque picture.
std::array<int, 3> borderColour(const ImageRgba8& image) {
  std::array<std::vector<int>, 3> channels;
  auto add = [&](int x, int y) {
    const std::uint8_t* p = &image.pixels[(std::size_t(y) * image.width + x) * 4];
    for (int c = 0; c < 3; ++c) channels[c].push_back(p[c]);
  };
  for (int x = 0; x < image.width; ++x) {
    add(x, 0);
    if (image.height > 1) add(x, image.height - 1);
  }
  for (int y = 1; y + 1 < image.height; ++y) {
    add(0, y);
    if (image.width > 1) add(image.width - 1, y);
  }
  std::array<int, 3> colour{};
  for (int c = 0; c < 3; ++c) {
    auto& v = channels[c];
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    colour[c] = v[v.size() / 2];
  }
  return colour;
}

/// Bilinear sample of the field (clamped to the grid).
double sample(const Field& f, double x, double y) {
  x = std::clamp(x, 0.0, f.width - 1.0);
  y = std::clamp(y, 0.0, f.height - 1.0);
  const int i = std::min(int(x), f.width - 2), j = std::min(int(y), f.height - 2);
  const double s = x - i, t = y - j;
  return (1 - t) * ((1 - s) * f.at(i, j) + s * f.at(i + 1, j)) +
         t * ((1 - s) * f.at(i, j + 1) + s * f.at(i + 1, j + 1));
}

/// Max filter over a disk of radius r: moves the iso line outward by r in
/// every direction. The disk is its integer points plus points every half
/// pixel on its rim, sampled bilinearly, so that the growth is r along the
/// diagonals too (integer points alone give r/√2 there for r = 2).
/// O(pixels · r²).
std::vector<double> dilate(const Field& f, double r) {
  std::vector<Vec2> offsets;
  const int ri = int(std::floor(r));
  for (int dy = -ri; dy <= ri; ++dy)
    for (int dx = -ri; dx <= ri; ++dx)
      if (dx * dx + dy * dy <= r * r) offsets.emplace_back(dx, dy);
  const int rim = std::max(8, int(std::ceil(2 * kPi * r / 0.5)));
  for (int k = 0; k < rim; ++k)
    offsets.emplace_back(r * std::cos(2 * kPi * k / rim), r * std::sin(2 * kPi * k / rim));
  std::vector<double> out(f.values.size(), 0.0);
  for (int j = 0; j < f.height; ++j)
    for (int i = 0; i < f.width; ++i) {
      double m = f.at(i, j);
      for (const Vec2& o : offsets) m = std::max(m, sample(f, i + o.x(), j + o.y()));
      out[std::size_t(j) * f.width + i] = m;
    }
  return out;
}

Field coverageField(const ImageRgba8& image, const CutoutOptions& options) {
  const std::size_t pixelCount = std::size_t(image.width) * image.height;
  bool anyTransparent = false;
  for (std::size_t k = 0; k < pixelCount && !anyTransparent; ++k)
    anyTransparent = image.pixels[4 * k + 3] != 255;

  Field field;
  field.pad = 1 + int(std::ceil(options.expand));
  field.width = image.width + 2 * field.pad;
  field.height = image.height + 2 * field.pad;
  field.values.assign(std::size_t(field.width) * field.height, 0.0);
  std::array<int, 3> background{};
  if (anyTransparent) {
    field.iso = options.alphaThreshold;
  } else {
    field.iso = 0.5;
    background = borderColour(image);
  }
  bool any = false;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const std::uint8_t* p = &image.pixels[(std::size_t(y) * image.width + x) * 4];
      double value;
      if (anyTransparent) {
        value = p[3] / 255.0;
      } else {
        int d = 0;
        for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(int(p[c]) - background[c]));
        // A hard mask: interpolating a colour distance would place the
        // outline by the tolerance rather than between the pixels.
        value = d / 255.0 > options.colorTolerance ? 1.0 : 0.0;
      }
      field.values[std::size_t(y + field.pad) * field.width + x + field.pad] = value;
      any = any || value >= field.iso;
    }
  if (!any)
    throw InvalidInput(anyTransparent
                           ? "image has no pixel with alpha at or above the threshold"
                           : "opaque image has no pixel that differs from its border colour",
                       "image");

  if (options.expand > 0) field.values = dilate(field, options.expand);
  return field;
}

/// Marching squares: closed rings with the region on their left (positive
/// shoelace area for outer rings, negative for holes).
std::vector<Ring> marchingSquares(const Field& f) {
  const int W = f.width, H = f.height;
  const int horizontalCount = H * (W - 1);
  auto hEdge = [&](int i, int j) { return j * (W - 1) + i; };
  auto vEdge = [&](int i, int j) { return horizontalCount + j * W + i; };
  const int edgeCount = horizontalCount + (H - 1) * W;

  auto crossing = [&](int edge) -> Vec2 {
    int i0, j0, i1, j1;
    if (edge < horizontalCount) {
      j0 = j1 = edge / (W - 1);
      i0 = edge % (W - 1);
      i1 = i0 + 1;
    } else {
      const int e = edge - horizontalCount;
      j0 = e / W;
      i0 = i1 = e % W;
      j1 = j0 + 1;
    }
    const double a = f.at(i0, j0), b = f.at(i1, j1);
    const double t = std::clamp((f.iso - a) / (b - a), kCrossingMargin, 1 - kCrossingMargin);
    return f.position(i0, j0) + t * (f.position(i1, j1) - f.position(i0, j0));
  };

  std::vector<int> next(edgeCount, -1);
  for (int j = 0; j + 1 < H; ++j)
    for (int i = 0; i + 1 < W; ++i) {
      const bool in[4] = {f.inside(i, j), f.inside(i + 1, j), f.inside(i + 1, j + 1),
                          f.inside(i, j + 1)};
      if (in[0] == in[1] && in[1] == in[2] && in[2] == in[3]) continue;
      const Vec2 corner[4] = {f.position(i, j), f.position(i + 1, j), f.position(i + 1, j + 1),
                              f.position(i, j + 1)};
      // Edge k joins corners k and k+1 (mod 4).
      const int edge[4] = {hEdge(i, j), vEdge(i + 1, j), hEdge(i, j + 1), vEdge(i, j)};
      // Adds the segment between edges a and b, oriented so that the region
      // is on its left; `reference` is a corner strictly on one side of it.
      auto addSegment = [&](int a, int b, int reference) {
        Vec2 p = crossing(edge[a]), q = crossing(edge[b]);
        const bool left = cross(q - p, corner[reference] - p) > 0;
        if (left != in[reference]) std::swap(a, b);
        next[edge[a]] = edge[b];
      };
      std::vector<int> crossings;
      for (int k = 0; k < 4; ++k)
        if (in[k] != in[(k + 1) % 4]) crossings.push_back(k);
      if (crossings.size() == 2) {
        // Corner crossings[0]+1 lies between the two crossed edges: strictly on one side.
        addSegment(crossings[0], crossings[1], (crossings[0] + 1) % 4);
      } else {
        // Saddle: the cell's mean decides whether the inside corners connect.
        const double mean = (f.at(i, j) + f.at(i + 1, j) + f.at(i + 1, j + 1) + f.at(i, j + 1)) / 4;
        const bool centreInside = mean >= f.iso;
        // Cut off the two corners whose status differs from the centre's.
        const int first = in[0] != centreInside ? 0 : 1;
        for (int c : {first, first + 2}) addSegment((c + 3) % 4, c, c);
      }
    }

  std::vector<Ring> rings;
  std::vector<char> visited(edgeCount, 0);
  for (int start = 0; start < edgeCount; ++start) {
    if (next[start] < 0 || visited[start]) continue;
    Ring ring;
    for (int e = start; !visited[e]; e = next[e]) {
      if (next[e] < 0) throw NumericalFailure("marching squares produced an open outline");
      visited[e] = 1;
      ring.push_back(crossing(e));
    }
    rings.push_back(std::move(ring));
  }
  return rings;
}

double pointSegmentDistance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

/// Douglas–Peucker on the chain a → b of a closed ring (indices mod n):
/// marks in `kept` the vertices needed to stay within `tolerance`.
void simplifyChain(const Ring& ring, int a, int b, double tolerance, std::vector<char>& kept) {
  const int n = int(ring.size());
  std::vector<std::pair<int, int>> stack{{a, b}};
  while (!stack.empty()) {
    auto [s, e] = stack.back();
    stack.pop_back();
    double worst = -1;
    int worstIndex = -1;
    for (int k = (s + 1) % n; k != e; k = (k + 1) % n) {
      const double d = pointSegmentDistance(ring[k], ring[s], ring[e]);
      if (d > worst) worst = d, worstIndex = k;
    }
    if (worstIndex >= 0 && worst > tolerance) {
      kept[worstIndex] = 1;
      stack.emplace_back(s, worstIndex);
      stack.emplace_back(worstIndex, e);
    }
  }
}

/// Where a final edge came from, so that a crossing can be undone locally.
struct EdgeOrigin {
  int ring;
  int from, to;  // indices into the traced ring: the simplified span from → to
  bool chord;    // the cut of the sharp corner `from` (== to)
};

/// A traced ring, which of its vertices simplification keeps, and which of
/// them may be cut if sharp.
struct Simplification {
  const Ring* traced;
  std::vector<char> kept, mayCut;
};

/// Builds the simplified (and corner-cut) ring, recording each edge's origin.
Ring buildRing(const Simplification& s, int ringIndex, double cutLength,
               std::vector<EdgeOrigin>& origins) {
  const Ring& traced = *s.traced;
  std::vector<int> keptIndices;
  for (int k = 0; k < int(traced.size()); ++k)
    if (s.kept[k]) keptIndices.push_back(k);
  const int m = int(keptIndices.size());
  Ring out;
  // For each output vertex, the traced index it starts an edge from and
  // whether that edge is a chord.
  std::vector<std::pair<int, bool>> starts;
  for (int p = 0; p < m; ++p) {
    const int v = keptIndices[p];
    const Vec2& prev = traced[keptIndices[(p + m - 1) % m]];
    const Vec2& cur = traced[v];
    const Vec2& nxt = traced[keptIndices[(p + 1) % m]];
    const Vec2 a = cur - prev, b = nxt - cur;
    const double turn = std::atan2(cross(a, b), a.dot(b));
    const double d = std::min({cutLength, 0.3 * a.norm(), 0.3 * b.norm()});
    if (s.mayCut[v] && kPi - turn < kSharpCornerRadians && d > 0) {
      out.push_back(cur - a.normalized() * d);
      starts.emplace_back(v, true);
      out.push_back(cur + b.normalized() * d);
      starts.emplace_back(v, false);
    } else {
      out.push_back(cur);
      starts.emplace_back(v, false);
    }
  }
  for (std::size_t k = 0; k < starts.size(); ++k) {
    const auto [v, chord] = starts[k];
    const int to = chord ? v : starts[(k + 1) % starts.size()].first;
    origins.push_back({ringIndex, v, to, chord});
  }
  return out;
}

int orientation(const Vec2& a, const Vec2& b, const Vec2& c) {
  const double o = cross(b - a, c - a);
  return (o > 0) - (o < 0);
}

bool onSegment(const Vec2& a, const Vec2& b, const Vec2& p) {
  return std::min(a.x(), b.x()) <= p.x() && p.x() <= std::max(a.x(), b.x()) &&
         std::min(a.y(), b.y()) <= p.y() && p.y() <= std::max(a.y(), b.y());
}

/// Closed-segment intersection (touching counts).
bool segmentsIntersect(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const int o1 = orientation(a, b, c), o2 = orientation(a, b, d);
  const int o3 = orientation(c, d, a), o4 = orientation(c, d, b);
  if (o1 != o2 && o3 != o4) return true;
  return (o1 == 0 && onSegment(a, b, c)) || (o2 == 0 && onSegment(a, b, d)) ||
         (o3 == 0 && onSegment(c, d, a)) || (o4 == 0 && onSegment(c, d, b));
}

/// Pairs of edges (indices into the flattened edge list) that intersect other
/// than at a shared ring vertex. Uniform grid over the edges' boxes:
/// O(E) for outlines of bounded local density.
std::vector<std::pair<int, int>> crossingEdges(const std::vector<Ring>& rings) {
  struct Edge {
    Vec2 a, b;
    int ring, index, ringSize;
  };
  std::vector<Edge> edges;
  for (int r = 0; r < int(rings.size()); ++r) {
    const int n = int(rings[r].size());
    for (int k = 0; k < n; ++k) edges.push_back({rings[r][k], rings[r][(k + 1) % n], r, k, n});
  }
  constexpr double kCell = 4.0;
  std::unordered_map<long long, std::vector<int>> grid;
  auto key = [](long long x, long long y) { return (x << 32) ^ (y & 0xffffffffLL); };
  for (int e = 0; e < int(edges.size()); ++e) {
    const Vec2 lo = edges[e].a.cwiseMin(edges[e].b), hi = edges[e].a.cwiseMax(edges[e].b);
    for (long long y = std::floor(lo.y() / kCell); y <= std::floor(hi.y() / kCell); ++y)
      for (long long x = std::floor(lo.x() / kCell); x <= std::floor(hi.x() / kCell); ++x)
        grid[key(x, y)].push_back(e);
  }
  std::vector<std::pair<int, int>> found;
  for (auto& [cellKey, list] : grid)
    for (std::size_t p = 0; p < list.size(); ++p)
      for (std::size_t q = p + 1; q < list.size(); ++q) {
        const Edge &e = edges[list[p]], &f = edges[list[q]];
        if (e.ring == f.ring) {
          const int gap = std::abs(e.index - f.index);
          if (gap == 1 || gap == e.ringSize - 1) continue;  // share a vertex
        }
        if (segmentsIntersect(e.a, e.b, f.a, f.b))
          found.emplace_back(std::min(list[p], list[q]), std::max(list[p], list[q]));
      }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end()), found.end());
  return found;
}

/// Simplifies and corner-cuts every ring, then undoes both wherever edges
/// cross until none do. Traced rings never cross, so this terminates at worst
/// with the traced rings themselves.
std::vector<Ring> simplifyRings(const std::vector<Ring>& traced, double tolerance) {
  std::vector<Simplification> simplified;
  for (const Ring& ring : traced) {
    const int n = int(ring.size());
    Simplification s{&ring, std::vector<char>(n, tolerance > 0 ? 0 : 1), std::vector<char>(n, 1)};
    if (tolerance > 0) {
      int far = 0;
      for (int k = 1; k < n; ++k)
        if ((ring[k] - ring[0]).squaredNorm() > (ring[far] - ring[0]).squaredNorm()) far = k;
      s.kept[0] = s.kept[far] = 1;
      simplifyChain(ring, 0, far, tolerance, s.kept);
      simplifyChain(ring, far, 0, tolerance, s.kept);
      if (std::count(s.kept.begin(), s.kept.end(), 1) < 3)
        std::fill(s.kept.begin(), s.kept.end(), 1);
    }
    simplified.push_back(std::move(s));
  }
  const double cutLength = std::max(tolerance, 0.5);
  while (true) {
    std::vector<Ring> rings;
    std::vector<EdgeOrigin> origins;
    for (int r = 0; r < int(simplified.size()); ++r)
      rings.push_back(buildRing(simplified[r], r, cutLength, origins));
    const auto crossings = crossingEdges(rings);
    if (crossings.empty()) return rings;
    for (auto [e, f] : crossings)
      for (int g : {e, f}) {
        const EdgeOrigin& o = origins[g];
        Simplification& s = simplified[o.ring];
        const Ring& ring = *s.traced;
        const int n = int(ring.size());
        if (o.chord || s.mayCut[o.from] || s.mayCut[o.to]) {
          // Undo the cuts first: they are what usually brings rings together.
          s.mayCut[o.from] = s.mayCut[o.to] = 0;
          continue;
        }
        double worst = -1;
        int worstIndex = -1;
        for (int k = (o.from + 1) % n; k != o.to; k = (k + 1) % n) {
          const double d = pointSegmentDistance(ring[k], ring[o.from], ring[o.to]);
          if (d > worst) worst = d, worstIndex = k;
        }
        if (worstIndex >= 0) s.kept[worstIndex] = 1;
      }
  }
}

bool containsPoint(const Ring& ring, const Vec2& p) {
  bool in = false;
  const int n = int(ring.size());
  for (int i = 0, j = n - 1; i < n; j = i++) {
    const Vec2 &a = ring[i], &b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      in = !in;
  }
  return in;
}

}  // namespace

double ringArea(const Ring& ring) {
  double twice = 0;
  const int n = int(ring.size());
  for (int k = 0; k < n; ++k) twice += cross(ring[k], ring[(k + 1) % n]);
  return twice / 2;
}

double polygonArea(const Polygon& polygon) {
  double area = ringArea(polygon.outer);
  for (const Ring& hole : polygon.holes) area += ringArea(hole);  // holes are negative
  return area;
}

std::vector<Polygon> traceOutlines(const ImageRgba8& image, const CutoutOptions& options) {
  checkOptions(image, options);
  const Field field = coverageField(image, options);
  std::vector<Ring> rings = marchingSquares(field);
  rings.erase(
      std::remove_if(rings.begin(), rings.end(),
                     [&](const Ring& r) { return std::abs(ringArea(r)) < options.minSpeckArea; }),
      rings.end());
  if (rings.empty())
    throw InvalidInput("every piece of the region is smaller than minSpeckArea", "image");
  rings = simplifyRings(rings, options.simplifyTolerance);

  std::vector<Polygon> polygons;
  std::vector<double> areas;
  std::vector<const Ring*> holes;
  for (const Ring& ring : rings) {
    if (ringArea(ring) > 0) {
      polygons.push_back({ring, {}});
      areas.push_back(ringArea(ring));
    } else {
      holes.push_back(&ring);
    }
  }
  for (const Ring* hole : holes) {
    int best = -1;
    for (int p = 0; p < int(polygons.size()); ++p)
      if ((best < 0 || areas[p] < areas[best]) && containsPoint(polygons[p].outer, hole->front()))
        best = p;
    if (best < 0) throw NumericalFailure("a traced hole lies in no outer outline");
    polygons[best].holes.push_back(*hole);
  }
  std::vector<int> order(polygons.size());
  for (int k = 0; k < int(order.size()); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return areas[a] > areas[b]; });
  std::vector<Polygon> sorted;
  for (int k : order) sorted.push_back(std::move(polygons[k]));
  return sorted;
}

}  // namespace deform

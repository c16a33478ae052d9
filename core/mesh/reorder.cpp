#include "core/mesh/reorder.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

namespace deform {
namespace {

/// Cells per side of the Hilbert curve's grid.
constexpr std::uint32_t kCurveSide = 1u << 16;

/// The index along the Hilbert curve of cell (x, y) of a kCurveSide grid.
std::uint64_t hilbertIndex(std::uint32_t x, std::uint32_t y) {
  std::uint64_t d = 0;
  for (std::uint32_t s = kCurveSide / 2; s > 0; s /= 2) {
    const std::uint32_t rx = (x & s) ? 1 : 0, ry = (y & s) ? 1 : 0;
    d += static_cast<std::uint64_t>(s) * s * ((3 * rx) ^ ry);
    // Rotate the quadrant so that the curve's pieces join.
    if (ry == 0) {
      if (rx == 1) {
        x = kCurveSide - 1 - x;
        y = kCurveSide - 1 - y;
      }
      std::swap(x, y);
    }
  }
  return d;
}

/// The cell of coordinate v in [lo, lo + extent].
std::uint32_t cell(double v, double lo, double extent) {
  const double t = extent > 0 ? (v - lo) / extent : 0.0;
  if (!(t > 0)) return 0;  // also NaN
  return static_cast<std::uint32_t>(std::min(t, 1.0) * (kCurveSide - 1));
}

}  // namespace

Mesh2 spatiallyOrdered(const Mesh2& mesh) {
  const int nv = mesh.vertexCount(), nt = mesh.triangleCount();
  Mesh2 out;
  if (nv == 0) {
    out.triangles = mesh.triangles;
    return out;
  }
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
  for (int v = 0; v < nv; ++v)
    if (mesh.vertices.row(v).allFinite()) {
      lo = lo.cwiseMin(mesh.vertices.row(v).transpose());
      hi = hi.cwiseMax(mesh.vertices.row(v).transpose());
    }
  const Eigen::Vector2d extent = (hi - lo).cwiseMax(0.0);
  std::vector<std::uint64_t> key(nv);
  for (int v = 0; v < nv; ++v)
    key[v] = hilbertIndex(cell(mesh.vertices(v, 0), lo.x(), extent.x()),
                          cell(mesh.vertices(v, 1), lo.y(), extent.y()));
  std::vector<int> order(nv);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&key](int a, int b) { return key[a] < key[b]; });
  std::vector<int> renumber(nv);
  out.vertices.resize(nv, 2);
  for (int k = 0; k < nv; ++k) {
    renumber[order[k]] = k;
    out.vertices.row(k) = mesh.vertices.row(order[k]);
  }
  // Corner indices outside the mesh are kept as they are, for validation to report.
  const auto mapped = [&](int v) { return v >= 0 && v < nv ? renumber[v] : v; };
  std::vector<int> lowest(nt), triangles(nt);
  for (int t = 0; t < nt; ++t)
    lowest[t] = std::min(
        {mapped(mesh.triangles(t, 0)), mapped(mesh.triangles(t, 1)), mapped(mesh.triangles(t, 2))});
  std::iota(triangles.begin(), triangles.end(), 0);
  std::stable_sort(triangles.begin(), triangles.end(),
                   [&lowest](int a, int b) { return lowest[a] < lowest[b]; });
  out.triangles.resize(nt, 3);
  for (int k = 0; k < nt; ++k)
    for (int c = 0; c < 3; ++c) out.triangles(k, c) = mapped(mesh.triangles(triangles[k], c));
  return out;
}

}  // namespace deform

#include "core/render/raster_support.h"

#include <numeric>

namespace deform::raster {

std::vector<int> allIndices(int n) {
  std::vector<int> indices(n);
  std::iota(indices.begin(), indices.end(), 0);
  return indices;
}

std::vector<std::pair<int, int>> uniqueEdges(const Mesh2& mesh) {
  const int vertexCount = mesh.vertexCount();
  std::vector<int> start(vertexCount + 1, 0);
  const auto forEachEdge = [&](const auto& visit) {
    for (int t = 0; t < mesh.triangleCount(); ++t)
      for (int k = 0; k < 3; ++k) {
        const int a = mesh.triangles(t, k), b = mesh.triangles(t, (k + 1) % 3);
        visit(std::min(a, b), std::max(a, b));
      }
  };
  forEachEdge([&](int low, int) { ++start[low + 1]; });
  for (int v = 0; v < vertexCount; ++v) start[v + 1] += start[v];
  std::vector<int> other(start[vertexCount]);
  std::vector<int> next(start.begin(), start.end() - 1);
  forEachEdge([&](int low, int high) { other[next[low]++] = high; });
  std::vector<std::pair<int, int>> edges;
  edges.reserve(other.size() / 2 + 1);
  for (int v = 0; v < vertexCount; ++v) {
    const auto first = other.begin() + start[v], last = other.begin() + start[v + 1];
    std::sort(first, last);
    for (auto it = first; it != last; ++it)
      if (it == first || *it != *(it - 1)) edges.emplace_back(v, *it);
  }
  return edges;
}

RowBuckets bucketEdgesByRow(int rows, const std::vector<std::pair<int, int>>& edges,
                            const std::vector<Eigen::Vector2d>& pixel, double reach) {
  return bucketByRow(rows, allIndices(static_cast<int>(edges.size())), [&](int e) {
    const double y0 = pixel[edges[e].first].y(), y1 = pixel[edges[e].second].y();
    return std::pair<int, int>(static_cast<int>(std::floor(std::min(y0, y1) - reach)),
                               static_cast<int>(std::floor(std::max(y0, y1) + reach)));
  });
}

void checkOverlays(const std::vector<Eigen::Vector2d>& markers,
                   const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& segments) {
  for (std::size_t k = 0; k < markers.size(); ++k)
    if (!markers[k].allFinite())
      throw InvalidInput("marker " + std::to_string(k) + " is not finite",
                         "markers/" + std::to_string(k));
  for (std::size_t k = 0; k < segments.size(); ++k)
    if (!segments[k].first.allFinite() || !segments[k].second.allFinite())
      throw InvalidInput("segment " + std::to_string(k) + " has an end that is not finite",
                         "segments/" + std::to_string(k));
}

}  // namespace deform::raster

#include "core/mesh/delaunay.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <utility>
#include <vector>

namespace deform {
namespace {

std::uint64_t edgeKey(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

/// cot of the angle at o in the triangle (o, p, q), for a non-degenerate one.
double cotAt(const Eigen::Vector2d& o, const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
  const Eigen::Vector2d u = p - o, v = q - o;
  return u.dot(v) / std::abs(cross(u, v));
}

/// Relative slack of the Delaunay test: cocircular quadrilaterals (a regular
/// grid's squares) are left alone instead of flipped back and forth.
constexpr double kSlack = 1e-12;

}  // namespace

int flipToDelaunay(Mesh2& mesh) {
  Eigen::MatrixX3i& F = mesh.triangles;
  const auto P = [&](int v) -> Eigen::Vector2d { return mesh.vertices.row(v).transpose(); };
  // Undirected edge → the (at most two) triangles on it.
  std::unordered_map<std::uint64_t, std::array<int, 2>> sides;
  sides.reserve(static_cast<std::size_t>(F.rows()) * 2);
  for (int t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      auto [it, inserted] =
          sides.try_emplace(edgeKey(F(t, k), F(t, (k + 1) % 3)), std::array<int, 2>{t, -1});
      if (!inserted) it->second[1] = t;
    }
  std::vector<std::uint64_t> stack;
  stack.reserve(sides.size());
  for (const auto& [key, faces] : sides)
    if (faces[1] >= 0) stack.push_back(key);
  const auto replace = [&](int a, int b, int from, int to) {
    auto& faces = sides.at(edgeKey(a, b));
    faces[faces[0] == from ? 0 : 1] = to;
  };
  int flips = 0;
  while (!stack.empty()) {
    const std::uint64_t key = stack.back();
    stack.pop_back();
    const auto found = sides.find(key);
    if (found == sides.end() || found->second[1] < 0) continue;
    const int t1 = found->second[0], t2 = found->second[1];
    // t1 = (a, b, c) with the edge a→b, t2 = (b, a, d): d is right of a→b.
    int k1 = 0;
    const int u = static_cast<int>(key >> 32), w = static_cast<int>(key & 0xffffffffu);
    while (!((F(t1, k1) == u && F(t1, (k1 + 1) % 3) == w) ||
             (F(t1, k1) == w && F(t1, (k1 + 1) % 3) == u)))
      ++k1;
    const int a = F(t1, k1), b = F(t1, (k1 + 1) % 3), c = F(t1, (k1 + 2) % 3);
    int d = -1;
    for (int k = 0; k < 3; ++k)
      if (F(t2, k) != a && F(t2, k) != b) d = F(t2, k);
    const double cotC = cotAt(P(c), P(a), P(b)), cotD = cotAt(P(d), P(a), P(b));
    // Delaunay, cocircular, or not finite: left alone.
    if (!(cotC + cotD < -kSlack * (std::abs(cotC) + std::abs(cotD)))) continue;
    // Not locally Delaunay, so the quadrilateral a, d, b, c is convex; the
    // test below only guards against rounding.
    if (cross(P(d) - P(a), P(c) - P(a)) <= 0 || cross(P(b) - P(d), P(c) - P(d)) <= 0) continue;
    if (sides.count(edgeKey(c, d))) continue;
    F.row(t1) << a, d, c;
    F.row(t2) << d, b, c;
    sides.erase(found);
    sides[edgeKey(c, d)] = {t1, t2};
    replace(a, d, t2, t1);
    replace(b, c, t1, t2);
    for (const std::uint64_t next : {edgeKey(a, d), edgeKey(d, b), edgeKey(b, c), edgeKey(c, a)})
      stack.push_back(next);
    ++flips;
  }
  return flips;
}

}  // namespace deform

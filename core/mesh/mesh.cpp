#include "core/mesh/mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>

#include "core/base/errors.h"

namespace deform {
namespace {

std::string triangleAt(int t) { return "triangles/" + std::to_string(t); }

/// Union-find over vertex indices with path halving.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int find(int x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

void checkIndicesAndCoordinates(const Mesh2& mesh) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  if (F.rows() == 0) throw InvalidInput("a mesh needs at least one triangle", "triangles");
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int c = 0; c < 2; ++c)
      if (!std::isfinite(V(i, c)))
        throw InvalidInput("vertex " + std::to_string(i) + " has a non-finite coordinate",
                           "vertices/" + std::to_string(i) + "/" + std::to_string(c));
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    for (int k = 0; k < 3; ++k)
      if (F(t, k) < 0 || F(t, k) >= V.rows())
        throw InvalidInput("triangle " + std::to_string(t) + " refers to vertex " +
                               std::to_string(F(t, k)) + ", but the mesh has " +
                               std::to_string(V.rows()) + " vertices",
                           triangleAt(t) + "/" + std::to_string(k));
    if (F(t, 0) == F(t, 1) || F(t, 1) == F(t, 2) || F(t, 0) == F(t, 2))
      throw InvalidInput("triangle " + std::to_string(t) + " repeats a vertex", triangleAt(t));
  }
}

void checkAreas(const Mesh2& mesh, const MeshLimits& limits) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const Eigen::Vector2d a = V.row(F(t, 0)), b = V.row(F(t, 1)), c = V.row(F(t, 2));
    const double longest =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    const double area = signedArea(mesh, static_cast<int>(t));
    // Finite coordinates near the largest double (1e308) overflow in these
    // products: the area comes out infinite or NaN, which has no sign.
    if (!std::isfinite(area) || !std::isfinite(longest))
      throw InvalidInput(
          "triangle " + std::to_string(t) + " is too large: its area overflows a double",
          triangleAt(t));
    if (std::abs(area) <= limits.relativeAreaTolerance * longest)
      throw InvalidInput("triangle " + std::to_string(t) + " has zero area", triangleAt(t));
  }
}

/// Checks edge-manifoldness, repeated triangles and combinatorial orientation
/// consistency; counts boundary edges.
int checkEdges(const Mesh2& mesh) {
  const auto& F = mesh.triangles;
  const VertexTriangles incident(mesh);
  int boundaryEdges = 0;
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const std::array<int, 3> tv = {F(t, 0), F(t, 1), F(t, 2)};
    for (int k = 0; k < 3; ++k) {
      const int a = tv[k], b = tv[(k + 1) % 3];
      int sharing = 0;
      for (int p = incident.start[a]; p < incident.start[a + 1]; ++p) {
        const int s = incident.triangles[p];
        if (s == t) continue;
        for (int m = 0; m < 3; ++m) {
          const int sa = F(s, m), sb = F(s, (m + 1) % 3);
          if (sa == a && sb == b)
            throw InvalidInput("triangles " + std::to_string(t) + " and " + std::to_string(s) +
                                   " traverse edge (" + std::to_string(a) + ", " +
                                   std::to_string(b) +
                                   ") in the same direction: inconsistent orientation or "
                                   "overlapping triangles",
                               triangleAt(std::max<int>(t, s)));
          if (sa == b && sb == a) {
            ++sharing;
            const int third = F(s, (m + 2) % 3);
            if (third == tv[(k + 2) % 3])
              throw InvalidInput("triangle " + std::to_string(std::max<int>(t, s)) +
                                     " repeats triangle " + std::to_string(std::min<int>(t, s)),
                                 triangleAt(std::max<int>(t, s)));
          }
        }
      }
      if (sharing > 1)
        throw InvalidInput("edge (" + std::to_string(a) + ", " + std::to_string(b) +
                               ") is shared by more than two triangles (non-manifold)",
                           triangleAt(t));
      if (sharing == 0) ++boundaryEdges;
    }
  }
  return boundaryEdges;
}

}  // namespace

double signedArea(const Mesh2& mesh, int t) {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  const Eigen::Vector2d e1 = V.row(F(t, 1)) - V.row(F(t, 0));
  const Eigen::Vector2d e2 = V.row(F(t, 2)) - V.row(F(t, 0));
  return 0.5 * (e1.x() * e2.y() - e1.y() * e2.x());
}

VertexTriangles::VertexTriangles(const Mesh2& mesh) : start(mesh.vertexCount() + 1, 0) {
  const auto& F = mesh.triangles;
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) ++start[F(t, k) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  triangles.resize(start.back());
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int k = 0; k < 3; ++k) triangles[fill[F(t, k)]++] = static_cast<int>(t);
}

MeshReport validateMesh(Mesh2& mesh, const MeshLimits& limits) {
  checkIndicesAndCoordinates(mesh);
  checkAreas(mesh, limits);
  MeshReport report;
  report.boundaryEdgeCount = checkEdges(mesh);

  const int nv = mesh.vertexCount(), nf = mesh.triangleCount();
  auto& F = mesh.triangles;
  DisjointSets sets(nv);
  std::vector<char> referenced(nv, 0);
  for (int t = 0; t < nf; ++t) {
    sets.unite(F(t, 0), F(t, 1));
    sets.unite(F(t, 1), F(t, 2));
    for (int k = 0; k < 3; ++k) referenced[F(t, k)] = 1;
  }
  report.vertexComponent = Eigen::VectorXi::Constant(nv, -1);
  std::vector<int> rootToComponent(nv, -1);
  for (int v = 0; v < nv; ++v) {
    if (!referenced[v]) {
      report.unreferencedVertices.push_back(v);
      continue;
    }
    int& c = rootToComponent[sets.find(v)];
    if (c < 0) c = report.componentCount++;
    report.vertexComponent[v] = c;
  }
  report.triangleComponent.resize(nf);
  for (int t = 0; t < nf; ++t) report.triangleComponent[t] = report.vertexComponent[F(t, 0)];

  // Orientation: every component must have one sign of area; clockwise ones are flipped.
  std::vector<int> positive(report.componentCount, 0), negative(report.componentCount, 0);
  for (int t = 0; t < nf; ++t)
    ++(signedArea(mesh, t) > 0 ? positive : negative)[report.triangleComponent[t]];
  for (int t = 0; t < nf; ++t) {
    const int c = report.triangleComponent[t];
    if (positive[c] > 0 && negative[c] > 0) {
      const bool minority = (signedArea(mesh, t) > 0) == (positive[c] < negative[c]);
      if (minority)
        throw InvalidInput("triangle " + std::to_string(t) +
                               " is folded over: its orientation is opposite to the rest of its "
                               "component",
                           triangleAt(t));
    }
  }
  for (int c = 0; c < report.componentCount; ++c)
    if (positive[c] == 0) report.flippedComponents.push_back(c);
  if (!report.flippedComponents.empty())
    for (int t = 0; t < nf; ++t)
      if (positive[report.triangleComponent[t]] == 0) std::swap(F(t, 1), F(t, 2));
  return report;
}

double boundingDiagonal(const Mesh2& mesh) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d p = mesh.vertices.row(mesh.triangles(t, k));
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  return mesh.triangles.rows() ? (hi - lo).norm() : 0.0;
}

}  // namespace deform

#include "core/methods/arap_interpolation.h"

#include <Eigen/LU>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <queue>
#include <string>
#include <tuple>
#include <utility>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/numeric/fixed_rows.h"

namespace deform {
namespace {

constexpr double kTwoPi = 2 * M_PI;
/// Same degeneracy test as validateMesh's default MeshLimits.
constexpr double kRelativeAreaTolerance = 1e-12;
/// A map whose conformal (rotation-and-scale) part is below this fraction of
/// its norm has no meaningful rotation; it inherits its neighbour's angle.
constexpr double kUndeterminedRotation = 1e-12;

Eigen::Matrix2d rotation(double c, double s) {
  Eigen::Matrix2d R;
  R << c, -s, s, c;
  return R;
}

void checkPose(const Eigen::MatrixX2d& pose, Eigen::Index rows, const std::string& name) {
  if (pose.rows() != rows)
    throw InvalidInput("pose '" + name + "' has " + std::to_string(pose.rows()) +
                           " vertices, but the mesh has " + std::to_string(rows),
                       name);
  for (Eigen::Index i = 0; i < pose.rows(); ++i)
    if (!std::isfinite(pose(i, 0)) || !std::isfinite(pose(i, 1)))
      throw InvalidInput("vertex " + std::to_string(i) + " of pose '" + name + "' is not finite",
                         name + "/" + std::to_string(i));
}

/// Pairs of triangles sharing an edge, as a compressed adjacency list.
struct EdgeAdjacency {
  std::vector<int> start;  // #F+1
  std::vector<int> neighbours;

  explicit EdgeAdjacency(const Eigen::MatrixX3i& F) : start(F.rows() + 1, 0) {
    const std::int64_t nv = F.maxCoeff() + 1;
    std::vector<std::pair<std::int64_t, int>> edges;
    edges.reserve(3 * F.rows());
    for (Eigen::Index t = 0; t < F.rows(); ++t)
      for (int k = 0; k < 3; ++k) {
        const std::int64_t a = F(t, k), b = F(t, (k + 1) % 3);
        edges.emplace_back(std::min(a, b) * nv + std::max(a, b), static_cast<int>(t));
      }
    std::sort(edges.begin(), edges.end());
    std::vector<std::pair<int, int>> pairs;  // validated meshes are edge-manifold
    for (size_t e = 0; e + 1 < edges.size(); ++e)
      if (edges[e].first == edges[e + 1].first)
        pairs.emplace_back(edges[e].second, edges[e + 1].second);
    for (const auto& [s, u] : pairs) {
      ++start[s + 1];
      ++start[u + 1];
    }
    std::partial_sum(start.begin(), start.end(), start.begin());
    neighbours.resize(start.back());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (const auto& [s, u] : pairs) {
      neighbours[fill[s]++] = u;
      neighbours[fill[u]++] = s;
    }
  }
};

/// One triangle of the energy, packed for the per-frame right-hand side.
struct Cell {
  int v[3];
  /// Area in pose A.
  double area;
  /// Gradients (in pose A) of the three barycentric coordinates: the linear
  /// part of the map onto X is Σ_k X_k g_kᵀ.
  Eigen::Vector2d g[3];
  /// Consistent rotation angle and symmetric stretch: J_B = R(theta) S.
  double theta;
  Eigen::Matrix2d S;
  /// The linear part of the A→B map itself.
  Eigen::Matrix2d JB;
};

}  // namespace

struct ArapInterpolator::Impl {
  std::vector<Cell> cells;
  std::vector<int> freeIndex;        // #V, −1 unless solved for
  std::vector<int> freeVertex;       // inverse of freeIndex
  std::vector<int> vertexComponent;  // #V, −1 if unreferenced
  std::vector<int> unreferenced;
  Eigen::VectorXd weight;  // #V centroid weights (lumped areas of pose A)
  /// Per component: what moves on a straight line (centroid or anchor) in A
  /// and in B, and the anchor vertex (−1: centroid).
  std::vector<Eigen::Vector2d> keyA, keyB;
  std::vector<int> anchor;
  std::vector<double> weightSum;
  std::unique_ptr<FixedRowsSolver> system;  // L split by the free vertices

  /// Anchors, and the vertices solved for (all but one per component).
  void chooseFreeVertices(const ArapInterpolationOptions& options, int componentCount);
  /// What moves on a straight line per component: the anchor, or the
  /// centroid weighted by the lumped areas of A.
  void placeKeys(Eigen::VectorXd lumpedAreas, const Eigen::MatrixX2d& from,
                 const Eigen::MatrixX2d& to, int componentCount);
};

namespace {

/// The rotation of each triangle's A→B map, as a unit cosine and sine;
/// `determined` is false where the map has no meaningful rotation.
struct RawRotations {
  std::vector<double> cos, sin;
  std::vector<char> determined;
  double angle(int t) const { return std::atan2(sin[t], cos[t]); }
};

/// Per triangle: gradients in A, the A→B map and its polar rotation.
RawRotations polarCells(const Eigen::MatrixX3i& F, const Eigen::MatrixX2d& from,
                        const Eigen::MatrixX2d& to, std::vector<Cell>& cells) {
  const int nf = static_cast<int>(F.rows());
  cells.resize(nf);
  RawRotations raw{std::vector<double>(nf), std::vector<double>(nf), std::vector<char>(nf)};
  for (int t = 0; t < nf; ++t) {
    Cell& cell = cells[t];
    for (int k = 0; k < 3; ++k) cell.v[k] = F(t, k);
    const Eigen::Vector2d a = from.row(cell.v[0]), b = from.row(cell.v[1]), c = from.row(cell.v[2]);
    Eigen::Matrix2d P;  // edge vectors of A as columns
    P << b - a, c - a;
    const double det = P.determinant();
    const double longest =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (!(std::abs(0.5 * det) > kRelativeAreaTolerance * longest))
      throw InvalidInput("triangle " + std::to_string(t) + " is degenerate in pose 'from'",
                         "triangles/" + std::to_string(t));
    cell.area = 0.5 * std::abs(det);
    const Eigen::Matrix2d Pinv = P.inverse();
    cell.g[1] = Pinv.row(0).transpose();
    cell.g[2] = Pinv.row(1).transpose();
    cell.g[0] = -cell.g[1] - cell.g[2];
    Eigen::Matrix2d Q;  // edge vectors of B as columns
    Q.col(0) = (to.row(cell.v[1]) - to.row(cell.v[0])).transpose();
    Q.col(1) = (to.row(cell.v[2]) - to.row(cell.v[0])).transpose();
    cell.JB = Q * Pinv;
    // J = [p −q; q p] + [r s; s −r]: the rotation is that of the conformal part.
    const double p = 0.5 * (cell.JB(0, 0) + cell.JB(1, 1));
    const double q = 0.5 * (cell.JB(1, 0) - cell.JB(0, 1));
    const double h = std::hypot(p, q);
    raw.determined[t] = h > kUndeterminedRotation * cell.JB.norm();
    raw.cos[t] = raw.determined[t] ? p / h : 1.0;
    raw.sin[t] = raw.determined[t] ? q / h : 0.0;
  }
  return raw;
}

/// Consistent angles, propagated over edge-adjacent triangles: each triangle
/// takes the θ + 2πk nearest the neighbour it is reached from. Where the A→B
/// rotations wind around a vertex (a pinched, strongly sheared spot in B, as
/// at the inner corner of a sharply bent bar) no choice is consistent on
/// every edge, and the search leaves a cut where its fronts meet. Plain
/// breadth-first search puts that cut anywhere; growing a minimum spanning
/// tree of the wrapped angle differences (Prim, quality-guided phase
/// unwrapping) crosses the smoothest edges first and leaves the cut on the
/// roughest ones: on the 9,850-vertex bar bent by 90°, 13 triangles inverted
/// at t = ½ instead of 29. With no winding every spanning tree gives the same
/// angles. Where a component's triangles meet only at a vertex, the search
/// continues through that vertex. O(#F log #F).
Eigen::VectorXd unwrapAngles(const Mesh2& mesh, const std::vector<Cell>& cells,
                             const RawRotations& raw) {
  const int nf = mesh.triangleCount();
  const EdgeAdjacency adjacency(mesh.triangles);
  const VertexTriangles incident(mesh);
  Eigen::VectorXd angles(nf);
  std::vector<char> assigned(nf, 0);
  std::vector<int> order;  // triangles in the order they were assigned
  order.reserve(nf);
  using Step = std::tuple<double, int, int>;  // (wrapped |Δθ|, triangle, from)
  std::priority_queue<Step, std::vector<Step>, std::greater<Step>> front;
  auto assign = [&](int t, int parent) {
    const double angle = raw.angle(t);
    if (parent < 0)
      angles[t] = raw.determined[t] ? angle : 0.0;
    else if (!raw.determined[t])
      angles[t] = angles[parent];
    else
      angles[t] = angle + kTwoPi * std::round((angles[parent] - angle) / kTwoPi);
    assigned[t] = 1;
    order.push_back(t);
    for (int p = adjacency.start[t]; p < adjacency.start[t + 1]; ++p) {
      const int u = adjacency.neighbours[p];
      if (assigned[u]) continue;
      const double jump = raw.determined[t] && raw.determined[u]
                              ? std::abs(std::remainder(raw.angle(u) - angle, kTwoPi))
                              : M_PI;  // no rotation to compare: cross last
      front.emplace(jump, u, t);
    }
  };
  size_t bridgeScan = 0;
  int nextRoot = 0;
  while (order.size() < static_cast<size_t>(nf)) {
    if (!front.empty()) {
      const auto [jump, t, parent] = front.top();
      front.pop();
      if (!assigned[t]) assign(t, parent);
      continue;
    }
    // The edge-connected part is done: bridge through a shared vertex, or
    // start the next component at its lowest-numbered triangle.
    int bridged = -1, parent = -1;
    for (; bridgeScan < order.size(); ++bridgeScan) {
      const Cell& cell = cells[order[bridgeScan]];
      for (int k = 0; k < 3 && bridged < 0; ++k)
        for (int p = incident.start[cell.v[k]]; p < incident.start[cell.v[k] + 1]; ++p)
          if (!assigned[incident.triangles[p]]) {
            bridged = incident.triangles[p];
            parent = order[bridgeScan];
            break;
          }
      if (bridged >= 0) break;  // this triangle may have more unassigned neighbours
    }
    if (bridged < 0) {
      while (assigned[nextRoot]) ++nextRoot;
      bridged = nextRoot;
    }
    assign(bridged, parent);
  }
  return angles;
}

/// One 2πk per component: its area-weighted mean angle into (−π, π].
void centerAngles(const std::vector<Cell>& cells, const Eigen::VectorXi& triangleComponent,
                  int componentCount, Eigen::VectorXd& angles) {
  const int nf = static_cast<int>(cells.size());
  std::vector<double> angleSum(componentCount, 0), areaSum(componentCount, 0);
  for (int t = 0; t < nf; ++t) {
    const int c = triangleComponent[t];
    angleSum[c] += cells[t].area * angles[t];
    areaSum[c] += cells[t].area;
  }
  std::vector<double> offset(componentCount);
  for (int c = 0; c < componentCount; ++c) {
    const double mean = angleSum[c] / areaSum[c];
    double k = std::round(-mean / kTwoPi);
    if (mean + kTwoPi * k <= -M_PI) ++k;
    if (mean + kTwoPi * k > M_PI) --k;
    offset[c] = kTwoPi * k;
  }
  for (int t = 0; t < nf; ++t) angles[t] += offset[triangleComponent[t]];
}

/// Each cell's angle and stretch S = R(θ)ᵀ J, taking R from the exact cosine
/// and sine where they exist.
void setStretches(const RawRotations& raw, const Eigen::VectorXd& angles,
                  std::vector<Cell>& cells) {
  for (size_t t = 0; t < cells.size(); ++t) {
    Cell& cell = cells[t];
    cell.theta = angles[t];
    const Eigen::Matrix2d R = raw.determined[t]
                                  ? rotation(raw.cos[t], raw.sin[t])
                                  : rotation(std::cos(cell.theta), std::sin(cell.theta));
    cell.S = R.transpose() * cell.JB;
  }
}

}  // namespace

ArapInterpolator::ArapInterpolator(Mesh2 mesh, Eigen::MatrixX2d from, Eigen::MatrixX2d to,
                                   ArapInterpolationOptions options)
    : mesh_(std::move(mesh)), from_(std::move(from)), to_(std::move(to)), options_(options) {
  const MeshReport report = validateMesh(mesh_);
  const int nv = mesh_.vertexCount();
  checkPose(from_, nv, "from");
  checkPose(to_, nv, "to");
  componentCount_ = report.componentCount;

  auto impl = std::make_unique<Impl>();
  Impl& s = *impl;
  s.vertexComponent.assign(report.vertexComponent.data(),
                           report.vertexComponent.data() + report.vertexComponent.size());
  s.unreferenced = report.unreferencedVertices;
  if (options.anchor == ArapInterpolationOptions::Anchor::Vertex &&
      (options.anchorVertex < 0 || options.anchorVertex >= nv ||
       s.vertexComponent[options.anchorVertex] < 0))
    throw InvalidInput("the anchor vertex " + std::to_string(options.anchorVertex) +
                           " is out of range or referenced by no triangle",
                       "anchorVertex");

  const RawRotations raw = polarCells(mesh_.triangles, from_, to_, s.cells);
  angles_ = unwrapAngles(mesh_, s.cells, raw);
  centerAngles(s.cells, report.triangleComponent, componentCount_, angles_);
  setStretches(raw, angles_, s.cells);

  const Mesh2 poseA{from_, mesh_.triangles};
  s.chooseFreeVertices(options, componentCount_);
  s.placeKeys(lumpedMass(poseA), from_, to_, componentCount_);
  // Σ_t area_t ‖Σ_k X_k g_kᵀ − J‖²_F has the cotangent Laplacian of A as its
  // Hessian (up to a factor 2).
  s.system = std::make_unique<FixedRowsSolver>(cotangentLaplacian(poseA), s.freeIndex);
  impl_ = std::move(impl);
}

void ArapInterpolator::Impl::chooseFreeVertices(const ArapInterpolationOptions& options,
                                                int componentCount) {
  // Translations: per component, one vertex (the anchor, else its first
  // vertex) is removed from the system, which makes the Laplacian definite;
  // the component is translated afterwards.
  const int nv = static_cast<int>(vertexComponent.size());
  anchor.assign(componentCount, -1);
  if (options.anchor == ArapInterpolationOptions::Anchor::Vertex)
    anchor[vertexComponent[options.anchorVertex]] = options.anchorVertex;
  std::vector<int> pivot(anchor);
  for (int v = 0; v < nv; ++v) {
    const int c = vertexComponent[v];
    if (c >= 0 && pivot[c] < 0) pivot[c] = v;
  }
  freeIndex.assign(nv, -1);
  for (int v = 0; v < nv; ++v) {
    const int c = vertexComponent[v];
    if (c < 0 || pivot[c] == v) continue;
    freeIndex[v] = static_cast<int>(freeVertex.size());
    freeVertex.push_back(v);
  }
}

void ArapInterpolator::Impl::placeKeys(Eigen::VectorXd lumpedAreas, const Eigen::MatrixX2d& from,
                                       const Eigen::MatrixX2d& to, int componentCount) {
  weight = std::move(lumpedAreas);
  keyA.assign(componentCount, Eigen::Vector2d::Zero());
  keyB.assign(componentCount, Eigen::Vector2d::Zero());
  weightSum.assign(componentCount, 0);
  for (Eigen::Index v = 0; v < from.rows(); ++v) {
    const int c = vertexComponent[v];
    if (c < 0 || anchor[c] >= 0) continue;
    keyA[c] += weight[v] * from.row(v).transpose();
    keyB[c] += weight[v] * to.row(v).transpose();
    weightSum[c] += weight[v];
  }
  for (int c = 0; c < componentCount; ++c) {
    if (anchor[c] >= 0) {
      keyA[c] = from.row(anchor[c]).transpose();
      keyB[c] = to.row(anchor[c]).transpose();
    } else {
      keyA[c] /= weightSum[c];
      keyB[c] /= weightSum[c];
    }
  }
}

ArapInterpolator::~ArapInterpolator() = default;

Eigen::MatrixX2d ArapInterpolator::frame(double t) const {
  if (!std::isfinite(t)) throw InvalidInput("the interpolation time is not finite", "t");
  const Impl& s = *impl_;
  const int nv = mesh_.vertexCount();
  // The least-squares problem is linear, so it may be solved for the offset
  // from either key pose; taking the nearer one keeps rounding errors
  // proportional to the distance from it, so A and B come out to rounding.
  const bool fromB = t >= 0.5;
  const Eigen::MatrixX2d& key = fromB ? to_ : from_;

  // Right-hand side Σ_t area_t (J_t(t) − J_key) g_k per corner: O(#F).
  Eigen::MatrixX2d rhs = Eigen::MatrixX2d::Zero(nv, 2);
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  for (const Cell& cell : s.cells) {
    const double angle = t * cell.theta;
    const Eigen::Matrix2d Jt =
        rotation(std::cos(angle), std::sin(angle)) * ((1 - t) * I + t * cell.S);
    const Eigen::Matrix2d M = cell.area * (Jt - (fromB ? cell.JB : I));
    for (int k = 0; k < 3; ++k) rhs.row(cell.v[k]) += (M * cell.g[k]).transpose();
  }
  Eigen::MatrixX2d d(s.freeVertex.size(), 2);
  for (size_t f = 0; f < s.freeVertex.size(); ++f) d.row(f) = rhs.row(s.freeVertex[f]);
  s.system->solveInPlace(d);

  Eigen::MatrixX2d X = key;
  Eigen::MatrixX2d offset = Eigen::MatrixX2d::Zero(nv, 2);
  for (size_t f = 0; f < s.freeVertex.size(); ++f) offset.row(s.freeVertex[f]) = d.row(f);

  // Per component, the translation that puts the centroid (or anchor) on its
  // straight line: its displacement from the key pose, minus that of the solve.
  std::vector<Eigen::Vector2d> moved(componentCount_, Eigen::Vector2d::Zero());
  for (int v = 0; v < nv; ++v) {
    const int c = s.vertexComponent[v];
    if (c >= 0 && s.anchor[c] < 0) moved[c] += s.weight[v] * offset.row(v).transpose();
  }
  std::vector<Eigen::RowVector2d> shift(componentCount_);
  for (int c = 0; c < componentCount_; ++c) {
    const Eigen::Vector2d line = fromB ? Eigen::Vector2d((1 - t) * (s.keyA[c] - s.keyB[c]))
                                       : Eigen::Vector2d(t * (s.keyB[c] - s.keyA[c]));
    const Eigen::Vector2d solved = s.anchor[c] >= 0
                                       ? Eigen::Vector2d(offset.row(s.anchor[c]).transpose())
                                       : Eigen::Vector2d(moved[c] / s.weightSum[c]);
    shift[c] = (line - solved).transpose();
  }
  for (int v = 0; v < nv; ++v) {
    const int c = s.vertexComponent[v];
    if (c >= 0) X.row(v) += offset.row(v) + shift[c];
  }
  for (int v : s.unreferenced) X.row(v) = (1 - t) * from_.row(v) + t * to_.row(v);
  return X;
}

Eigen::MatrixX2d linearBlend(const Eigen::MatrixX2d& from, const Eigen::MatrixX2d& to, double t) {
  checkPose(from, from.rows(), "from");
  checkPose(to, from.rows(), "to");
  if (!std::isfinite(t)) throw InvalidInput("the interpolation time is not finite", "t");
  return (1 - t) * from + t * to;
}

}  // namespace deform

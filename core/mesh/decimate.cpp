#include "core/mesh/decimate.h"

#include <algorithm>
#include <cmath>

#include "core/base/huge_pages.h"

namespace deform {
namespace {

constexpr double kMaxBoundaryTurn = 0.35;  // radians (≈ 20°) a boundary vertex may sit on
constexpr double kMinQuality = 0.1;        // smallest accepted 4√3·area / Σ edge² (1 = equilateral)

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// 1 for an equilateral triangle, 0 for a degenerate one; negative if clockwise.
double quality(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const double sum = (b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm();
  return sum > 0 ? 2 * std::sqrt(3.0) * cross(b - a, c - a) / sum : 0;
}

/// A candidate collapse of edge (a, b), keyed by its squared length.
struct Candidate {
  double length2;
  int a, b;
  bool operator<(const Candidate& other) const {
    if (length2 != other.length2) return length2 < other.length2;
    if (a != other.a) return a < other.a;
    return b < other.b;
  }
};

class Decimator {
 public:
  Decimator(const Mesh2& mesh, const std::vector<int>& locked)
      : P_(mesh.vertices), F_(mesh.triangles), alive_(F_.rows(), 1), incident_(P_.rows()),
        locked_(P_.rows(), 0), removed_(P_.rows(), 0) {
    for (int t = 0; t < F_.rows(); ++t)
      for (int k = 0; k < 3; ++k) incident_[F_(t, k)].push_back(t);
    for (int v : locked) locked_[v] = 1;
    // Collapses never change whether a surviving vertex is on the boundary:
    // boundary vertices only merge along the boundary, interior ones into
    // anything. So the flags are computed once.
    boundary_.assign(P_.rows(), 0);
    for (int t = 0; t < F_.rows(); ++t)
      for (int k = 0; k < 3; ++k) {
        const int a = F_(t, k), b = F_(t, (k + 1) % 3);
        if (isBoundaryEdge(a, b)) boundary_[a] = boundary_[b] = 1;
      }
    remaining_ = 0;
    for (int v = 0; v < P_.rows(); ++v) remaining_ += !incident_[v].empty();
  }

  void run(int targetVertices) {
    // The edges, shortest first (ties by their vertices: a total order, so
    // the collapses do not depend on how the queue is kept). The initial
    // edges are sorted once and read in order; the edges that collapses
    // create go to a heap; the next candidate is the lesser of the two heads.
    std::vector<Candidate> initial;
    initial.reserve(static_cast<std::size_t>(F_.rows()) * 3 / 2 + P_.rows());
    adviseHugePages(initial.data(), initial.capacity() * sizeof(Candidate));
    for (int t = 0; t < F_.rows(); ++t)
      for (int k = 0; k < 3; ++k) {
        const int a = F_(t, k), b = F_(t, (k + 1) % 3);
        if (a < b || isBoundaryEdge(a, b)) initial.push_back(candidate(a, b));
      }
    std::sort(initial.begin(), initial.end());
    std::size_t next = 0;
    std::vector<Candidate> created;
    // About six new edges per collapse.
    created.reserve(6 * static_cast<std::size_t>(std::max(remaining_ - targetVertices, 0)));
    adviseHugePages(created.data(), created.capacity() * sizeof(Candidate));
    const auto later = [](const Candidate& x, const Candidate& y) { return y < x; };
    while (remaining_ > targetVertices && (next < initial.size() || !created.empty())) {
      Candidate c;
      if (created.empty() || (next < initial.size() && initial[next] < created.front())) {
        c = initial[next++];
      } else {
        std::pop_heap(created.begin(), created.end(), later);
        c = created.back();
        created.pop_back();
      }
      const int a = c.a, b = c.b;
      if (removed_[a] || removed_[b] || !adjacent(a, b)) continue;
      const int kept = tryCollapse(a, b) ? b : tryCollapse(b, a) ? a : -1;
      if (kept < 0) continue;
      // Each edge at the kept vertex once: a second copy of a candidate
      // would pop right after the first, with nothing changed between.
      neighbours(kept, scratch_);
      for (const int n : scratch_) {
        created.push_back(candidate(kept, n));
        std::push_heap(created.begin(), created.end(), later);
      }
    }
  }

  Candidate candidate(int a, int b) const { return {(P_.row(a) - P_.row(b)).squaredNorm(), a, b}; }

  CoarseMesh result() const {
    CoarseMesh out;
    std::vector<int> coarseIndex(P_.rows(), -1);
    for (int v = 0; v < P_.rows(); ++v)
      if (!removed_[v] && !incident_[v].empty()) {
        coarseIndex[v] = static_cast<int>(out.fineVertex.size());
        out.fineVertex.push_back(v);
      }
    out.mesh.vertices.resize(static_cast<Eigen::Index>(out.fineVertex.size()), 2);
    for (size_t c = 0; c < out.fineVertex.size(); ++c) out.mesh.vertices.row(c) = P_.row(out.fineVertex[c]);
    std::vector<int> kept;
    for (int t = 0; t < F_.rows(); ++t)
      if (alive_[t]) kept.push_back(t);
    out.mesh.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
    for (size_t i = 0; i < kept.size(); ++i)
      for (int k = 0; k < 3; ++k) out.mesh.triangles(i, k) = coarseIndex[F_(kept[i], k)];
    return out;
  }

 private:
  bool adjacent(int a, int b) const {
    for (int t : incident_[a])
      for (int k = 0; k < 3; ++k)
        if (F_(t, k) == b) return true;
    return false;
  }

  int sharedTriangles(int a, int b) const {
    int n = 0;
    for (int t : incident_[a])
      for (int k = 0; k < 3; ++k) n += F_(t, k) == b;
    return n;
  }
  bool isBoundaryEdge(int a, int b) const { return sharedTriangles(a, b) == 1; }

  bool isBoundaryVertex(int v) const { return boundary_[v]; }

  /// The neighbours of v, ascending, into `out` (its storage reused).
  void neighbours(int v, std::vector<int>& out) const {
    out.clear();
    for (int t : incident_[v])
      for (int k = 0; k < 3; ++k)
        if (F_(t, k) != v) out.push_back(F_(t, k));
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  /// Moves vertex a onto b, removing the triangles on edge ab, if legal.
  bool tryCollapse(int a, int b) {
    if (locked_[a]) return false;
    const bool boundaryA = isBoundaryVertex(a);
    if (boundaryA) {
      // Only along the boundary, and only where it is nearly straight at a.
      if (!isBoundaryEdge(a, b)) return false;
      int other = -1;
      neighbours(a, na_);
      for (int n : na_)
        if (n != b && isBoundaryEdge(a, n)) other = n;
      if (other < 0) return false;
      const Eigen::Vector2d in = P_.row(a) - P_.row(other), out = P_.row(b) - P_.row(a);
      if (std::abs(std::atan2(cross(in, out), in.dot(out))) > kMaxBoundaryTurn) return false;
    } else if (isBoundaryVertex(b) && isBoundaryEdge(a, b)) {
      return false;
    }
    // Link condition: the common neighbours of a and b are exactly the apexes
    // of the triangles on edge ab.
    std::vector<int>& apexes = apexes_;
    apexes.clear();
    for (int t : incident_[a]) {
      int at = -1;
      for (int k = 0; k < 3; ++k)
        if (F_(t, k) == b) at = k;
      if (at >= 0)
        for (int k = 0; k < 3; ++k)
          if (F_(t, k) != a && F_(t, k) != b) apexes.push_back(F_(t, k));
    }
    neighbours(a, na_);
    neighbours(b, nb_);
    common_.clear();
    std::set_intersection(na_.begin(), na_.end(), nb_.begin(), nb_.end(), std::back_inserter(common_));
    std::sort(apexes.begin(), apexes.end());
    if (common_ != apexes) return false;
    // The triangles that keep a, moved to b, must stay counter-clockwise and not too thin.
    for (int t : incident_[a]) {
      bool hasB = false;
      Eigen::Vector2d corner[3];
      for (int k = 0; k < 3; ++k) {
        hasB |= F_(t, k) == b;
        corner[k] = F_(t, k) == a ? Eigen::Vector2d(P_.row(b)) : Eigen::Vector2d(P_.row(F_(t, k)));
      }
      if (!hasB && quality(corner[0], corner[1], corner[2]) < kMinQuality) return false;
    }
    // Collapse.
    for (int t : incident_[a]) {
      bool hasB = false;
      for (int k = 0; k < 3; ++k) hasB |= F_(t, k) == b;
      if (hasB) {
        alive_[t] = 0;
        for (int k = 0; k < 3; ++k) {
          auto& list = incident_[F_(t, k)];
          if (F_(t, k) != a) list.erase(std::find(list.begin(), list.end(), t));
        }
      } else {
        for (int k = 0; k < 3; ++k)
          if (F_(t, k) == a) F_(t, k) = b;
        incident_[b].push_back(t);
      }
    }
    incident_[a].clear();
    removed_[a] = 1;
    --remaining_;
    return true;
  }

  Eigen::MatrixX2d P_;
  Eigen::MatrixX3i F_;
  std::vector<char> alive_;
  std::vector<std::vector<int>> incident_;
  std::vector<char> locked_, removed_, boundary_;
  // Scratch lists, kept to reuse their storage.
  std::vector<int> scratch_, na_, nb_, apexes_, common_;
  int remaining_ = 0;
};

}  // namespace

CoarseMesh decimate(const Mesh2& mesh, const std::vector<int>& locked, int targetVertices) {
  Decimator decimator(mesh, locked);
  decimator.run(targetVertices);
  return decimator.result();
}

}  // namespace deform

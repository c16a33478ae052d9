#include "core/methods/pin_roles.h"

#include <cmath>
#include <functional>
#include <queue>
#include <string>
#include <utility>

#include "core/base/errors.h"

namespace deform::pinning {

PinRoles::PinRoles(const Mesh2& rest, const MeshReport& report, std::vector<MeshPin> pins)
    : rest(&rest), nv(rest.vertexCount()), pins(std::move(pins)) {
  const int np = static_cast<int>(this->pins.size());
  pinOfVertex.assign(nv, -1);
  for (int p = 0; p < np; ++p) {
    const MeshPin& pin = this->pins[p];
    const std::string at = std::to_string(p);
    if (!pin.isVertex()) {
      checkPointPin(rest, pin, at);
      continue;
    }
    const int v = pin.vertex;
    if (v >= nv) throw InvalidInput("pin vertex " + std::to_string(v) + " is out of range", at);
    if (pinOfVertex[v] >= 0)
      throw InvalidInput("vertex " + std::to_string(v) + " is pinned twice", at);
    pinOfVertex[v] = p;
  }

  component.assign(report.vertexComponent.data(),
                   report.vertexComponent.data() + report.vertexComponent.size());
  pinsInComponent.assign(report.componentCount, 0);
  firstPin.assign(report.componentCount, -1);
  for (int p = 0; p < np; ++p) {
    const int c = this->pins[p].component(rest, report);
    if (c < 0) continue;
    if (pinsInComponent[c]++ == 0) firstPin[c] = p;
  }

  // No pin → held at rest; one pin → translated with it; more → solved.
  role.assign(nv, Role::Held);
  anchorPin.assign(nv, -1);
  freeIndex.assign(nv, -1);
  for (int v = 0; v < nv; ++v) {
    const int c = component[v];
    if (pinOfVertex[v] >= 0) {
      role[v] = Role::Pinned;
    } else if (c >= 0 && pinsInComponent[c] == 1) {
      role[v] = Role::Translated;
      anchorPin[v] = firstPin[c];
    } else if (solved(v)) {
      role[v] = Role::Free;
      freeIndex[v] = static_cast<int>(freeVertex.size());
      freeVertex.push_back(v);
    }
  }
}

void PinRoles::checkTargets(const Eigen::MatrixX2d& targets) const {
  if (targets.rows() != static_cast<Eigen::Index>(pins.size()))
    throw InvalidInput("expected " + std::to_string(pins.size()) + " targets (one per pin), got " +
                           std::to_string(targets.rows()),
                       "targets");
  for (Eigen::Index p = 0; p < targets.rows(); ++p)
    if (!targets.row(p).allFinite())
      throw InvalidInput("target is not finite", "targets/" + std::to_string(p));
}

void PinRoles::checkAngles(const std::vector<double>& angles) const {
  if (angles.empty()) return;
  if (angles.size() != pins.size())
    throw InvalidInput("expected " + std::to_string(pins.size()) + " pin angles, got " +
                           std::to_string(angles.size()),
                       "targets");
  for (size_t p = 0; p < angles.size(); ++p)
    if (std::isinf(angles[p]))
      throw InvalidInput("the angle is not finite", "targets/" + std::to_string(p) + "/angle");
}

void PinRoles::placeKnown(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X,
                          const std::vector<double>& angles) const {
  // A translated component follows its pin: rest + (target − pin's rest),
  // turned about the pin when it has an angle.
  std::vector<Eigen::Matrix2d> turn(angles.size(), Eigen::Matrix2d::Identity());
  for (size_t p = 0; p < angles.size(); ++p)
    if (!std::isnan(angles[p]))
      turn[p] << std::cos(angles[p]), -std::sin(angles[p]), std::sin(angles[p]), std::cos(angles[p]);
  for (int v = 0; v < nv; ++v) {
    switch (role[v]) {
      case Role::Pinned:
        X.row(v) = targets.row(pinOfVertex[v]);
        break;
      case Role::Held:
        X.row(v) = rest->vertices.row(v);
        break;
      case Role::Translated: {
        const int p = anchorPin[v];
        const Eigen::Vector2d d = rest->vertices.row(v).transpose() - pins[p].rest(*rest);
        X.row(v) = targets.row(p) + (turn.empty() ? d : turn[p] * d).transpose();
        break;
      }
      case Role::Free:
        break;
    }
  }
}

namespace {

/// Each pin's reach: `reach`, or half the distance to the nearest other pin
/// when that is less. The pins are bucketed in a grid of about one pin per
/// cell, and each looks at rings of cells about its own until they are
/// farther than its reach: O(#P) for pins spread over a shape (many vertex
/// pins of a fine mesh included).
std::vector<double> pinReach(const std::vector<Eigen::Vector2d>& at, double reach) {
  const size_t np = at.size();
  std::vector<double> reachOf(np, reach);
  if (np < 2 || !(reach > 0)) return reachOf;
  Eigen::Vector2d lo = at[0], hi = at[0];
  for (const Eigen::Vector2d& p : at) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1e-300);
  const int side = std::max(1, std::min(4096, static_cast<int>(std::sqrt(static_cast<double>(np)))));
  const double cell = extent / side * (1 + 1e-12);
  const auto cellOf = [&](double v, double origin) {
    return std::min(side - 1, static_cast<int>((v - origin) / cell));
  };
  std::vector<int> start(static_cast<size_t>(side) * side + 1, 0), order(np);
  const auto bucket = [&](size_t p) { return cellOf(at[p].y(), lo.y()) * side + cellOf(at[p].x(), lo.x()); };
  for (size_t p = 0; p < np; ++p) ++start[bucket(p) + 1];
  for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (size_t p = 0; p < np; ++p) order[fill[bucket(p)]++] = static_cast<int>(p);
  }
  // Rings of cells about each pin's own, outwards, until the ring is
  // farther than twice the reach found so far.
  for (size_t p = 0; p < np; ++p) {
    const int cx = cellOf(at[p].x(), lo.x()), cy = cellOf(at[p].y(), lo.y());
    for (int ring = 0; ring <= side && (ring - 1) * cell <= 2 * reachOf[p]; ++ring)
      for (int y = cy - ring; y <= cy + ring; ++y) {
        if (y < 0 || y >= side) continue;
        const int step = (y == cy - ring || y == cy + ring) ? 1 : 2 * ring;
        for (int x = cx - ring; x <= cx + ring; x += std::max(1, step)) {
          if (x < 0 || x >= side) continue;
          for (int k = start[y * side + x]; k < start[y * side + x + 1]; ++k)
            if (order[k] != static_cast<int>(p))
              reachOf[p] = std::min(reachOf[p], 0.5 * (at[p] - at[order[k]]).norm());
        }
      }
  }
  return reachOf;
}

}  // namespace

TurnRegions turnRegions(const PinRoles& roles, double reach) {
  const Mesh2& mesh = *roles.rest;
  const auto& P = mesh.vertices;
  const auto& F = mesh.triangles;
  const int nv = roles.nv, nt = mesh.triangleCount();
  // Vertex neighbours through the triangles, compressed (with repeats).
  std::vector<int> start(nv + 1, 0), next(6 * static_cast<size_t>(nt));
  for (int t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) start[F(t, k) + 1] += 2;
  for (int v = 0; v < nv; ++v) start[v + 1] += start[v];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int t = 0; t < nt; ++t)
      for (int k = 0; k < 3; ++k) {
        const int v = F(t, k);
        next[fill[v]++] = F(t, (k + 1) % 3);
        next[fill[v]++] = F(t, (k + 2) % 3);
      }
  }
  TurnRegions regions;
  std::vector<double> distance(nv, INFINITY);
  regions.vertexPin.assign(nv, -1);
  const size_t np = roles.pins.size();
  std::vector<Eigen::Vector2d> at(np);
  for (size_t p = 0; p < np; ++p) at[p] = roles.pins[p].rest(mesh);
  const std::vector<double> reachOf = pinReach(at, reach);
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  // A pin's own vertices start its region, however far they are.
  const auto seed = [&](int v, int p) {
    const double d = (P.row(v).transpose() - at[p]).norm();
    if (roles.solved(v) && d < distance[v]) {
      distance[v] = d;
      regions.vertexPin[v] = p;
      queue.push({d, v});
    }
  };
  for (size_t p = 0; p < roles.pins.size(); ++p) {
    const MeshPin& pin = roles.pins[p];
    if (pin.isVertex())
      seed(pin.vertex, static_cast<int>(p));
    else
      for (int k = 0; k < 3; ++k) seed(F(pin.triangle, k), static_cast<int>(p));
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > distance[v]) continue;
    const int p = regions.vertexPin[v];
    for (int q = start[v]; q < start[v + 1]; ++q) {
      const int u = next[q];
      const double du = (P.row(u).transpose() - at[p]).norm();
      if (du <= reachOf[p] && du < distance[u]) {
        distance[u] = du;
        regions.vertexPin[u] = p;
        queue.push({du, u});
      }
    }
  }
  regions.trianglePin.assign(nt, -1);
  for (size_t p = 0; p < roles.pins.size(); ++p)
    if (!roles.pins[p].isVertex()) regions.trianglePin[roles.pins[p].triangle] = static_cast<int>(p);
  for (int t = 0; t < nt; ++t) {
    if (regions.trianglePin[t] >= 0 || !roles.solved(F(t, 0))) continue;
    int best = -1;
    for (int k = 0; k < 3 && best < 0; ++k)
      if (roles.pinOfVertex[F(t, k)] >= 0) best = roles.pinOfVertex[F(t, k)];
    if (best < 0) {
      double closest = INFINITY;
      for (int k = 0; k < 3; ++k)
        if (regions.vertexPin[F(t, k)] >= 0 && distance[F(t, k)] < closest) {
          closest = distance[F(t, k)];
          best = regions.vertexPin[F(t, k)];
        }
      if (best < 0) continue;
      const Eigen::Vector2d centroid = (P.row(F(t, 0)) + P.row(F(t, 1)) + P.row(F(t, 2))).transpose() / 3;
      if ((centroid - at[best]).norm() > reachOf[best]) continue;
    }
    regions.trianglePin[t] = best;
  }
  return regions;
}

}  // namespace deform::pinning

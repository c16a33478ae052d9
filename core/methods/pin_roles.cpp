#include "core/methods/pin_roles.h"

#include <string>
#include <utility>

#include "core/base/errors.h"

namespace deform::pinning {

PinRoles::PinRoles(const Mesh2& rest, const MeshReport& report, std::vector<int> pins)
    : rest(&rest), nv(rest.vertexCount()), pins(std::move(pins)) {
  const int np = static_cast<int>(this->pins.size());
  pinOfVertex.assign(nv, -1);
  for (int p = 0; p < np; ++p) {
    const int v = this->pins[p];
    const std::string at = std::to_string(p);
    if (v < 0 || v >= nv)
      throw InvalidInput("pin vertex " + std::to_string(v) + " is out of range", at);
    if (pinOfVertex[v] >= 0)
      throw InvalidInput("vertex " + std::to_string(v) + " is pinned twice", at);
    pinOfVertex[v] = p;
  }

  component.assign(report.vertexComponent.data(),
                   report.vertexComponent.data() + report.vertexComponent.size());
  pinsInComponent.assign(report.componentCount, 0);
  firstPin.assign(report.componentCount, -1);
  for (int p = 0; p < np; ++p) {
    const int c = component[this->pins[p]];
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

void PinRoles::placeKnown(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X) const {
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
        X.row(v) = rest->vertices.row(v) + targets.row(p) - rest->vertices.row(pins[p]);
        break;
      }
      case Role::Free:
        break;
    }
  }
}

}  // namespace deform::pinning

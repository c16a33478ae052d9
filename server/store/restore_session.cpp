#include "server/store/restore_session.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <stdexcept>

#include "core/image/image.h"
#include "core/mesh/pins.h"

namespace deform::server {
namespace {

/// Checks stored handles against their mesh: vertices in range, each handle
/// holding some, no two sharing one.
void checkHandles(const std::vector<Handle>& handles, int vertexCount) {
  std::vector<char> held(static_cast<std::size_t>(vertexCount), 0);
  for (const Handle& handle : handles) {
    if (handle.vertices.empty()) throw std::runtime_error("a handle holds no vertex");
    for (int v : handle.vertices) {
      if (v < 0 || v >= vertexCount) throw std::runtime_error("a handle vertex is out of range");
      if (held[v]) throw std::runtime_error("two handles hold vertex " + std::to_string(v));
      held[v] = 1;
    }
  }
}

/// The stored weights as a skinning of `handles`, or null when there are
/// none or they cannot be used (warned about: the session keeps its handles,
/// without weights, for them to be computed again).
std::shared_ptr<const Skinning> skinningOf(const StoredSession& stored) {
  if (stored.handles.empty() || !stored.weights) return nullptr;
  const Eigen::MatrixXd& weights = stored.weights->weights;
  if (weights.rows() != stored.mesh.vertices.rows() ||
      weights.cols() != static_cast<Eigen::Index>(stored.handles.size())) {
    spdlog::warn("session {}: ignoring its stored weights: they are {}×{} for {} vertices and {} "
                 "handles",
                 stored.summary.id, weights.rows(), weights.cols(), stored.mesh.vertices.rows(),
                 stored.handles.size());
    return nullptr;
  }
  return std::make_shared<const Skinning>(stored.mesh, stored.handles, weights,
                                          stored.weights->report);
}

/// The stored picture, or null when there is none or it cannot be decoded
/// (warned about: the shape is then drawn flat).
std::shared_ptr<const ImageRgba8> imageOf(const StoredSession& stored) {
  if (stored.image.empty()) return nullptr;
  try {
    return std::make_shared<const ImageRgba8>(decodeImage(stored.image));
  } catch (const std::exception& e) {
    spdlog::warn("session {}: ignoring its stored picture: {}", stored.summary.id, e.what());
    return nullptr;
  }
}

}  // namespace

bool isSessionId(const std::string& text) {
  return text.size() == 32 && std::all_of(text.begin(), text.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

std::shared_ptr<Session> restoreSession(StoredSession stored) {
  const std::string& id = stored.summary.id;
  MeshReport report = validateMesh(stored.mesh);
  // Stored pins are checked against the mesh: vertex pins as resolvePins
  // checks them, point pins for a triangle and weights of a point in it (the
  // deformer checks the rest when it is built).
  std::vector<PinSpec> specs;
  for (std::size_t i = 0; i < stored.pins.size(); ++i) {
    const MeshPin& pin = stored.pins[i];
    if (pin.isVertex())
      specs.emplace_back().vertex = pin.vertex;
    else
      checkPointPin(stored.mesh, pin, std::to_string(i));
  }
  resolvePins(stored.mesh, report, specs);
  std::vector<MeshPin> pins = std::move(stored.pins);
  if (stored.pose.rows() == 0 && stored.mesh.vertices.rows() > 0) {
    // None stored yet, or unreadable: the rest pose keeps the shape usable.
    stored.pose = stored.mesh.vertices;
    stored.poseFromDeform = false;
  }
  for (const std::string& damage : stored.damage)
    spdlog::warn("session {}: {} could not be read and was left out", id, damage);
  if (stored.pose.rows() != stored.mesh.vertices.rows())
    throw std::runtime_error("the pose has " + std::to_string(stored.pose.rows()) + " rows for " +
                             std::to_string(stored.mesh.vertices.rows()) + " vertices");
  checkHandles(stored.handles, stored.mesh.vertexCount());
  for (const auto& [name, pose] : stored.poses)
    if (pose.rows() != stored.mesh.vertices.rows())
      throw std::runtime_error("stored pose \"" + name + "\" has " + std::to_string(pose.rows()) +
                               " rows");

  std::shared_ptr<const Skinning> skinning = skinningOf(stored);
  std::shared_ptr<const ImageRgba8> image = imageOf(stored);
  auto session = std::make_shared<Session>(id, std::move(stored.summary.name),
                                           std::move(stored.mesh), std::move(report),
                                           std::move(image));
  session->setKeep(stored.keep);
  session->restore(std::move(pins), std::move(stored.pose), stored.poseFromDeform,
                   std::move(stored.handles), std::move(skinning), std::move(stored.poses));
  return session;
}

}  // namespace deform::server

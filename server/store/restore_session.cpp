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

/// The record's stored weights, or null when it has none or they cannot be
/// used (warned about: the session keeps its handles, without weights).
std::shared_ptr<const Skinning> readWeights(const SessionRecord& record,
                                            const std::filesystem::path& weightsFile) {
  if (record.handles.empty() || !record.weights) return nullptr;
  try {
    const std::string bytes = readFile(weightsFile);
    if (checksumOf(bytes) != record.weights->checksum)
      throw std::runtime_error("its checksum does not match the session file");
    Eigen::MatrixXd weights = decodeWeightsFile(bytes, record.mesh.vertices.rows(),
                                                static_cast<Eigen::Index>(record.handles.size()));
    return std::make_shared<const Skinning>(record.mesh, record.handles, std::move(weights),
                                            record.weights->report);
  } catch (const std::exception& e) {
    spdlog::warn("session {}: ignoring the stored weights {}: {}", record.id,
                 weightsFile.string(), e.what());
    return nullptr;
  }
}

/// The record's stored image, or null when it has none or it cannot be used
/// (warned about: the shape is then drawn flat); `checksum` is set to its
/// checksum ("" without one).
std::shared_ptr<const ImageRgba8> readImage(const SessionRecord& record,
                                            const std::filesystem::path& imageFile,
                                            std::string& checksum) {
  checksum.clear();
  if (!record.image) return nullptr;
  try {
    const std::string bytes = readFile(imageFile);
    if (checksumOf(bytes) != record.image->checksum)
      throw std::runtime_error("its checksum does not match the session file");
    ImageRgba8 decoded = decodeImage(bytes);
    if (decoded.width != record.image->width || decoded.height != record.image->height)
      throw std::runtime_error("its size does not match the session file");
    checksum = record.image->checksum;
    return std::make_shared<const ImageRgba8>(std::move(decoded));
  } catch (const std::exception& e) {
    spdlog::warn("session {}: ignoring the stored image {}: {}", record.id, imageFile.string(),
                 e.what());
    return nullptr;
  }
}

}  // namespace

bool isSessionId(const std::string& text) {
  return text.size() == 32 && std::all_of(text.begin(), text.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

std::shared_ptr<Session> restoreSession(SessionRecord record,
                                        const std::filesystem::path& weightsFile,
                                        const std::filesystem::path& imageFile,
                                        std::string& imageChecksum) {
  MeshReport report = validateMesh(record.mesh);
  std::vector<PinSpec> specs(record.pins.size());
  for (std::size_t i = 0; i < specs.size(); ++i) specs[i].vertex = record.pins[i];
  std::vector<int> pins = resolvePins(record.mesh, report, specs);
  if (record.pose.rows() == 0 && record.mesh.vertices.rows() > 0) {
    // Unreadable (see decodeSessionFile): the rest pose keeps the shape usable.
    record.pose = record.mesh.vertices;
    record.poseFromDeform = false;
  }
  for (const std::string& damage : record.damage)
    spdlog::warn("session {}: {} could not be read and was left out", record.id, damage);
  if (record.pose.rows() != record.mesh.vertices.rows())
    throw std::runtime_error("the pose has " + std::to_string(record.pose.rows()) + " rows for " +
                             std::to_string(record.mesh.vertices.rows()) + " vertices");
  checkHandles(record.handles, record.mesh.vertexCount());
  for (const auto& [name, stored] : record.poses)
    if (stored.rows() != record.mesh.vertices.rows())
      throw std::runtime_error("stored pose \"" + name + "\" has " + std::to_string(stored.rows()) +
                               " rows");

  std::shared_ptr<const Skinning> skinning = readWeights(record, weightsFile);
  std::shared_ptr<const ImageRgba8> image = readImage(record, imageFile, imageChecksum);
  auto session =
      std::make_shared<Session>(std::move(record.id), std::move(record.name),
                                std::move(record.mesh), std::move(report), std::move(image));
  session->restore(std::move(pins), std::move(record.pose), record.poseFromDeform,
                   std::move(record.handles), std::move(skinning), std::move(record.poses));
  return session;
}

}  // namespace deform::server

#include "server/store/legacy_sessions.h"

#include <spdlog/spdlog.h>

#include <stdexcept>
#include <system_error>

#include "server/session_file.h"
#include "server/store/file_medium_io.h"

namespace deform::server::legacy {
namespace {

constexpr const char* kSession = ".json";
constexpr const char* kWeights = ".weights";
constexpr const char* kImage = ".image";
constexpr const char* kTombstone = ".deleted";
constexpr const char* kExtensions[] = {kSession, kWeights, kImage};

std::filesystem::path fileOf(const std::filesystem::path& shapes, const std::string& id,
                             const char* extension) {
  return shapes / (id + extension);
}

/// The stored weights of `record`, checked against the checksum it records.
StoredWeights weightsOf(const std::filesystem::path& shapes, const SessionRecord& record) {
  const std::optional<std::string> bytes = readIfExists(fileOf(shapes, record.id, kWeights));
  if (!bytes) throw std::runtime_error("the weights file is missing");
  if (checksumOf(*bytes) != record.weights->checksum)
    throw std::runtime_error("its checksum does not match the session file");
  return {decodeWeightsFile(*bytes, record.mesh.vertices.rows(),
                            static_cast<Eigen::Index>(record.handles.size())),
          record.weights->report};
}

std::string imageOf(const std::filesystem::path& shapes, const SessionRecord& record) {
  const std::optional<std::string> bytes = readIfExists(fileOf(shapes, record.id, kImage));
  if (!bytes) throw std::runtime_error("the image file is missing");
  if (checksumOf(*bytes) != record.image->checksum)
    throw std::runtime_error("its checksum does not match the session file");
  return *bytes;
}

}  // namespace

bool stored(const std::filesystem::path& shapes, const std::string& id) {
  return identityOf(fileOf(shapes, id, kSession)) && !identityOf(fileOf(shapes, id, kTombstone));
}

void collectIds(const std::filesystem::path& shapes, std::set<std::string>& ids) {
  std::error_code error;
  std::set<std::string> files, tombstones;
  for (const auto& entry : std::filesystem::directory_iterator(shapes, error)) {
    const std::filesystem::path& path = entry.path();
    if (path.extension() == kSession) files.insert(path.stem().string());
    if (path.extension() == kTombstone) tombstones.insert(path.stem().string());
  }
  if (error) throw storageError("cannot list", shapes, error.value());
  for (const std::string& id : files)
    if (!tombstones.count(id) && id.front() != '.') ids.insert(id);
}

StoredSession load(const std::filesystem::path& shapes, const std::string& id) {
  SessionRecord record = decodeSessionFile(readFile(fileOf(shapes, id, kSession)));
  if (record.id != id) throw std::runtime_error("the id does not match the file name");
  StoredSession session;
  session.version = 1;
  Mesh2 validated = record.mesh;
  session.summary = {id, record.name, record.mesh.vertexCount(), record.mesh.triangleCount(),
                     validateMesh(validated).componentCount};
  if (!record.handles.empty() && record.weights) {
    try {
      session.weights = weightsOf(shapes, record);
    } catch (const std::exception& e) {
      session.damage.push_back(std::string("the weights (") + e.what() + ")");
    }
  }
  if (record.image) {
    try {
      session.image = imageOf(shapes, record);
    } catch (const std::exception& e) {
      session.damage.push_back(std::string("the image (") + e.what() + ")");
    }
  }
  session.mesh = std::move(record.mesh);
  session.pins = std::move(record.pins);
  session.pose = std::move(record.pose);
  session.poseFromDeform = record.poseFromDeform;
  session.handles = std::move(record.handles);
  session.poses = std::move(record.poses);
  session.damage.insert(session.damage.begin(), record.damage.begin(), record.damage.end());
  return session;
}

void removeFiles(const std::filesystem::path& shapes, const std::string& id) {
  for (const char* extension : kExtensions) {
    std::error_code error;
    std::filesystem::remove(fileOf(shapes, id, extension), error);
    if (error) spdlog::warn("session {}: cannot remove its legacy file: {}", id, error.message());
    // Left by a write that never finished.
    std::filesystem::remove(fileOf(shapes, id, extension) += kTemporarySuffix, error);
  }
}

void quarantine(const std::filesystem::path& shapes, const std::string& id,
                const std::filesystem::path& folder) {
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  for (const char* extension : kExtensions) {
    const std::filesystem::path file = fileOf(shapes, id, extension);
    if (!std::filesystem::exists(file, error)) continue;
    std::filesystem::rename(file, folder / file.filename(), error);
    if (error)
      spdlog::error("session {}: cannot move {} to {}: {}", id, file.string(), folder.string(),
                    error.message());
  }
}

}  // namespace deform::server::legacy

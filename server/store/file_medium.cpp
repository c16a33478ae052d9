#include "server/store/file_medium.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <stdexcept>
#include <system_error>

#include "server/store/blob.h"
#include "server/store/legacy_sessions.h"
#include "server/store/part_text.h"

namespace deform::server {
namespace {

constexpr const char* kFormat = "deform-session";
constexpr int kFormatVersion = 2;
constexpr const char* kPartPrefixes[] = {"mesh-", "pose-", "weights-", "poses-", "image-"};
/// How often a read begins again when writes keep removing the parts it
/// reads; each round is one write of another process.
constexpr int kReadAttempts = 8;

using Json = proto::Json;
/// Parts to write, by file name.
using Parts = std::map<std::string, std::string>;

std::string addPart(Parts& parts, const char* prefix, std::string bytes, const char* suffix) {
  std::string name = prefix + checksumOf(bytes) + suffix;
  parts.emplace(name, std::move(bytes));
  return name;
}

void putWeights(Json& manifest, const StoredWeights* weights, Parts& parts) {
  if (!weights) {
    manifest.erase("weights");
    return;
  }
  Json record = proto::weightsReportJson(weights->report);
  record["file"] = addPart(parts, "weights-", encodeWeightsBlob(weights->weights), ".bin");
  manifest["weights"] = std::move(record);
}

/// Puts what `delta` changes into `manifest`, and the parts it names into `parts`.
void applyDelta(Json& manifest, const SessionDelta& delta, Parts& parts) {
  if (delta.pins) manifest["pins"] = pinsText(*delta.pins);
  if (delta.pose) {
    manifest["pose"] = addPart(parts, "pose-", encodePoseBlob(*delta.pose), ".bin");
    manifest["pose_from_deform"] = delta.poseFromDeform;
  }
  if (delta.handles) {
    manifest["handles"] = proto::handlesJson(*delta.handles);
    putWeights(manifest, delta.weights, parts);
  } else if (delta.weightsOnly) {
    putWeights(manifest, delta.weights, parts);
  }
  Json& poses = manifest["poses"];
  for (const auto& [name, pose] : delta.poses) {
    if (pose)
      poses[name] = addPart(parts, "poses-", encodePoseBlob(*pose), ".bin");
    else
      poses.erase(name);
  }
}

Json newManifest(const SessionSummary& summary) {
  return {{"format", kFormat},
          {"version", kFormatVersion},
          {"revision", 1},
          {"id", summary.id},
          {"name", summary.name},
          {"vertex_count", summary.vertexCount},
          {"triangle_count", summary.triangleCount},
          {"components", summary.components},
          {"pins", Json::array()},
          {"pose_from_deform", false},
          {"handles", Json::array()},
          {"poses", Json::object()}};
}

/// The manifest's text parsed and its format checked.
/// @throws std::exception when it is not a manifest
Json parseManifest(const std::string& text) {
  Json manifest = proto::parseJson(text);
  if (!manifest.is_object() || manifest.value("format", "") != kFormat ||
      manifest.value("version", 0) != kFormatVersion ||
      !manifest.at("revision").is_number_unsigned())
    throw std::runtime_error("not a session manifest");
  return manifest;
}

SessionSummary summaryOf(const Json& manifest) {
  return {manifest.at("id").get<std::string>(), manifest.at("name").get<std::string>(),
          manifest.at("vertex_count").get<int>(), manifest.at("triangle_count").get<int>(),
          manifest.at("components").get<int>()};
}

/// Every part file the manifest names.
std::set<std::string> partsNamedBy(const Json& manifest) {
  std::set<std::string> names;
  for (const char* member : {"mesh", "image", "pose"})
    if (const auto it = manifest.find(member); it != manifest.end())
      names.insert(it->get<std::string>());
  if (const auto it = manifest.find("weights"); it != manifest.end())
    names.insert(it->at("file").get<std::string>());
  for (const auto& [name, file] : manifest.at("poses").items())
    names.insert(file.get<std::string>());
  return names;
}

bool isPartFile(const std::string& name) {
  for (const char* prefix : kPartPrefixes)
    if (name.rfind(prefix, 0) == 0) return true;
  return false;
}

/// Thrown inside a read when a part vanished because a write replaced the
/// manifest meanwhile: the read begins again.
struct ReadAgain {};

}  // namespace

FileMedium::FileMedium(std::filesystem::path dataDir, WriteFile writeFile)
    : dataDir_(std::move(dataDir)), shapes_(dataDir_ / "shapes"), writeFile_(std::move(writeFile)) {
  for (const char* folder : {"shapes", "settings", "leases"})
    std::filesystem::create_directories(dataDir_ / folder);
}

std::filesystem::path FileMedium::directoryOf(const std::string& id) const { return shapes_ / id; }

void FileMedium::writeFile(const std::filesystem::path& path, const std::string& content) const {
  if (writeFile_)
    writeFile_(path, content);
  else
    writeFileAtomically(path, content);
}

void FileMedium::remember(const std::string& id, std::uint64_t version,
                          const FileIdentity& identity) {
  std::lock_guard lock(mutex_);
  seen_[id] = {version, identity};
}

void FileMedium::create(const SessionSummary& summary, const Mesh2& mesh, std::string_view image,
                        bool keep, const StoredSession* state) {
  const std::string& id = summary.id;
  if (!usableId(id)) throw StorageError("not a usable session id: " + id, EINVAL);
  Json manifest = newManifest(summary);
  Parts parts;
  manifest["mesh"] = addPart(parts, "mesh-", encodeMeshBlob(mesh), ".bin");
  if (!image.empty()) manifest["image"] = addPart(parts, "image-", std::string(image), "");
  if (state) {
    SessionDelta delta;
    delta.pins = &state->pins;
    if (state->pose.rows() > 0) delta.pose = &state->pose;
    delta.poseFromDeform = state->poseFromDeform;
    delta.handles = &state->handles;
    delta.weights = state->weights ? &*state->weights : nullptr;
    for (const auto& [name, pose] : state->poses) delta.poses[name] = &pose;
    applyDelta(manifest, delta, parts);
  }
  const std::filesystem::path building = shapes_ / (".new-" + id + "-" + randomSuffix());
  std::error_code error;
  if (!std::filesystem::create_directory(building, error))
    throw storageError("cannot create", building, error ? error.value() : EEXIST);
  try {
    for (const auto& [name, bytes] : parts) writeFile(building / name, bytes);
    writeFile(building / kLock, "");
    writeFile(building / kUsed, "");
    if (keep) writeFile(building / kKeep, "");
    writeFile(building / kManifest, proto::dumpJson(manifest));
    // Fails when the id is taken: a directory is never renamed over another.
    if (::rename(building.c_str(), directoryOf(id).c_str()) != 0)
      throw storageError("cannot rename " + building.string() + " to", directoryOf(id), errno);
    syncDirectory(shapes_);
  } catch (...) {
    std::filesystem::remove_all(building, error);
    throw;
  }
  if (const auto identity = identityOf(directoryOf(id) / kManifest)) remember(id, 1, *identity);
}

void FileMedium::insert(const NewSession& session) {
  create(session.summary, *session.mesh, session.image, session.keep, nullptr);
}

std::optional<StoredSession> FileMedium::read(const std::string& id) {
  if (!usableId(id)) return std::nullopt;
  if (std::optional<StoredSession> stored = readDirectory(id)) return stored;
  if (!legacy::stored(shapes_, id)) return std::nullopt;
  std::vector<std::string> damage = migrate(id);
  std::optional<StoredSession> stored = readDirectory(id);
  if (stored) stored->damage.insert(stored->damage.begin(), damage.begin(), damage.end());
  return stored;
}

namespace {

using PartReader = std::function<std::optional<std::string>(const std::string&)>;

/// Reads an optional part into `decode`; a part that is missing or does not
/// decode is named in `damage` instead.
void readOptionalPart(const std::string& what, const std::string& name, const PartReader& part,
                      const std::function<void(const std::string&)>& decode,
                      std::vector<std::string>& damage) {
  try {
    const std::optional<std::string> bytes = part(name);
    if (!bytes) throw std::runtime_error("its file " + name + " is missing");
    decode(*bytes);
  } catch (const StorageError&) {
    throw;
  } catch (const std::exception& e) {
    damage.push_back(what + " (" + e.what() + ")");
  }
}

/// The session a manifest names.
/// @throws std::exception when the manifest or mesh is damaged, ReadAgain
///         when a part vanished, StorageError on an I/O failure
StoredSession sessionOf(const Json& manifest, const PartReader& part) {
  StoredSession session;
  session.version = manifest.at("revision").get<std::uint64_t>();
  session.summary = summaryOf(manifest);
  const std::string meshFile = manifest.at("mesh").get<std::string>();
  const std::optional<std::string> mesh = part(meshFile);
  if (!mesh) throw std::runtime_error("its mesh " + meshFile + " is missing");
  session.mesh = decodeMeshBlob(*mesh);
  session.pins = pinsOf(manifest.at("pins"));
  session.poseFromDeform = manifest.at("pose_from_deform").get<bool>();
  session.handles = handlesOf(manifest.at("handles"));
  const Eigen::Index rows = session.mesh.vertices.rows();
  std::vector<std::string>& damage = session.damage;
  if (const auto image = manifest.find("image"); image != manifest.end())
    readOptionalPart(
        "the image", image->get<std::string>(), part,
        [&](const std::string& bytes) {
          if ("image-" + checksumOf(bytes) != image->get<std::string>())
            throw std::runtime_error("its checksum does not match its name");
          session.image = bytes;
        },
        damage);
  if (const auto pose = manifest.find("pose"); pose != manifest.end())
    readOptionalPart(
        "the pose", pose->get<std::string>(), part,
        [&](const std::string& bytes) { session.pose = decodePoseBlob(bytes, rows); }, damage);
  if (const auto weights = manifest.find("weights"); weights != manifest.end()) {
    const proto::WeightsReport report = weightsReportOf(*weights);
    const auto columns = static_cast<Eigen::Index>(session.handles.size());
    readOptionalPart(
        "the weights", weights->at("file").get<std::string>(), part,
        [&](const std::string& bytes) {
          session.weights = StoredWeights{decodeWeightsBlob(bytes, rows, columns), report};
        },
        damage);
  }
  for (const auto& [name, file] : manifest.at("poses").items()) {
    const std::size_t before = damage.size();
    readOptionalPart(
        "stored pose \"" + name + "\"", file.get<std::string>(), part,
        [&, name = name](const std::string& bytes) {
          session.poses.emplace(name, decodePoseBlob(bytes, rows));
        },
        damage);
    if (damage.size() != before) session.damagedPoses.push_back(name);
  }
  return session;
}

}  // namespace

std::optional<StoredSession> FileMedium::readDirectory(const std::string& id) {
  const std::filesystem::path directory = directoryOf(id);
  const std::filesystem::path manifestFile = directory / kManifest;
  for (int attempt = 0; attempt < kReadAttempts; ++attempt) {
    FileIdentity identity;
    const std::optional<std::string> text = readIfExists(manifestFile, &identity);
    if (!text) {
      // A directory is renamed into place with its manifest, and away whole.
      if (identityOf(directory) && !identityOf(manifestFile)) quarantine(id, "it has no manifest");
      if (!identityOf(directory)) return std::nullopt;
      continue;
    }
    const PartReader part = [&](const std::string& name) {
      std::optional<std::string> bytes = readIfExists(directory / name);
      // Removed by a write that replaced the manifest since it was read.
      if (!bytes && identityOf(manifestFile) != identity) throw ReadAgain{};
      return bytes;
    };
    try {
      StoredSession session = sessionOf(parseManifest(*text), part);
      session.keep = identityOf(directory / kKeep).has_value();
      remember(id, session.version, identity);
      return session;
    } catch (const ReadAgain&) {
      continue;
    } catch (const StorageError&) {
      throw;
    } catch (const std::exception& e) {
      // Renamed over while it was read: the newer manifest may be whole.
      if (identityOf(manifestFile) != identity) continue;
      quarantine(id, e.what());
    }
  }
  throw StorageError("session " + id + " kept changing while it was read", EAGAIN);
}

std::vector<std::string> FileMedium::migrate(const std::string& id) {
  FileLock lock(dataDir_ / "legacy.lock", true);
  // Converted by another process meanwhile, or removed.
  if (identityOf(directoryOf(id)) || !legacy::stored(shapes_, id)) return {};
  StoredSession session;
  try {
    session = legacy::load(shapes_, id);
  } catch (const StorageError&) {
    throw;
  } catch (const std::exception& e) {
    const std::filesystem::path folder = dataDir_ / "quarantine";
    legacy::quarantine(shapes_, id, folder);
    spdlog::error("session {} cannot be read ({}); its files were moved to {} for inspection", id,
                  e.what(), folder.string());
    throw DamagedSession("session " + id + " cannot be read: " + e.what());
  }
  create(session.summary, session.mesh, session.image, false, &session);
  legacy::removeFiles(shapes_, id);
  spdlog::info("session {}: converted to the directory layout", id);
  return session.damage;
}

void FileMedium::quarantine(const std::string& id, const std::string& reason) {
  const std::filesystem::path folder = dataDir_ / "quarantine";
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  moveDirectory(id, folder / (id + "-" + randomSuffix()));
  {
    std::lock_guard lock(mutex_);
    seen_.erase(id);
  }
  spdlog::error("session {} cannot be read ({}); it was moved to {} for inspection", id, reason,
                folder.string());
  throw DamagedSession("session " + id + " cannot be read: " + reason);
}

Medium::Outcome FileMedium::write(const std::string& id, std::uint64_t version,
                                  const SessionDelta& delta) {
  if (!usableId(id)) return Outcome::Gone;
  const std::filesystem::path directory = directoryOf(id);
  // Never creates the directory: a removed session stays removed.
  FileLock lock(directory / kLock, false);
  if (!lock.held() || !lock.stillAt(directory / kLock)) return Outcome::Gone;
  const std::optional<std::string> text = readIfExists(directory / kManifest);
  if (!text) return Outcome::Gone;
  Json manifest;
  try {
    manifest = parseManifest(*text);
  } catch (const std::exception& e) {
    throw DamagedSession("session " + id + ": its manifest does not parse: " + e.what());
  }
  if (manifest.at("revision").get<std::uint64_t>() != version) return Outcome::Superseded;
  manifest["revision"] = version + 1;
  writeParts(id, std::move(manifest), delta);
  try {
    touch(id);
  } catch (const StorageError& e) {
    spdlog::warn("session {}: cannot mark it used: {}", id, e.what());
  }
  return Outcome::Written;
}

void FileMedium::writeParts(const std::string& id, Json manifest, const SessionDelta& delta) {
  const std::filesystem::path directory = directoryOf(id);
  Parts parts;
  applyDelta(manifest, delta, parts);
  std::vector<std::filesystem::path> added;
  try {
    for (const auto& [name, bytes] : parts) {
      const std::filesystem::path file = directory / name;
      if (identityOf(file)) continue;  // named by its content: already stored
      writeFile(file, bytes);
      added.push_back(file);
    }
    writeFile(directory / kManifest, proto::dumpJson(manifest));
  } catch (...) {
    std::error_code ignored;
    for (const std::filesystem::path& file : added) std::filesystem::remove(file, ignored);
    throw;
  }
  if (const auto identity = identityOf(directory / kManifest))
    remember(id, manifest.at("revision").get<std::uint64_t>(), *identity);
  collectGarbage(directory, manifest);
}

void FileMedium::collectGarbage(const std::filesystem::path& directory, const Json& manifest) {
  const std::set<std::string> named = partsNamedBy(manifest);
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(directory, error)) {
    const std::string name = entry.path().filename().string();
    if (!isPartFile(name) || named.count(name)) continue;
    std::error_code ignored;
    std::filesystem::remove(entry.path(), ignored);
  }
  if (error) spdlog::warn("cannot list {}: {}", directory.string(), error.message());
}

bool FileMedium::moveDirectory(const std::string& id, const std::filesystem::path& target,
                               const std::function<bool()>& stillWanted) {
  const std::filesystem::path directory = directoryOf(id);
  FileLock lock(directory / kLock, false);
  if (lock.held() ? !lock.stillAt(directory / kLock) : !identityOf(directory)) return false;
  if (stillWanted && !stillWanted()) return false;
  if (::rename(directory.c_str(), target.c_str()) != 0) {
    if (errno == ENOENT) return false;
    throw storageError("cannot move " + directory.string() + " to", target, errno);
  }
  syncDirectory(shapes_);
  return true;
}

bool FileMedium::removeSession(const std::string& id, const std::function<bool()>& stillWanted) {
  if (!usableId(id)) return false;
  bool removed = false;
  // The FileStore files first: a conversion that read them before is then
  // finished (it holds the same lock), and its directory is removed below.
  if (legacy::stored(shapes_, id)) {
    FileLock lock(dataDir_ / "legacy.lock", true);
    if (legacy::stored(shapes_, id) && (!stillWanted || stillWanted())) {
      legacy::removeFiles(shapes_, id);
      removed = true;
    }
  }
  const std::filesystem::path gone = shapes_ / (".gone-" + id + "-" + randomSuffix());
  if (moveDirectory(id, gone, stillWanted)) {
    std::error_code error;
    std::filesystem::remove_all(gone, error);
    if (error) spdlog::warn("cannot delete {}: {}", gone.string(), error.message());
    removed = true;
  }
  std::lock_guard lock(mutex_);
  seen_.erase(id);
  return removed;
}

bool FileMedium::remove(const std::string& id) { return removeSession(id, {}); }

bool FileMedium::changedSince(const std::string& id, std::uint64_t version) {
  std::pair<std::uint64_t, FileIdentity> seen{0, {}};
  {
    std::lock_guard lock(mutex_);
    if (const auto it = seen_.find(id); it != seen_.end()) seen = it->second;
  }
  if (!usableId(id)) return true;
  try {
    const std::filesystem::path manifestFile = directoryOf(id) / kManifest;
    if (seen.first == version && identityOf(manifestFile) == seen.second) return false;
    // Not the version this process last saw: read the manifest's revision.
    FileIdentity identity;
    const std::optional<std::string> text = readIfExists(manifestFile, &identity);
    if (!text) return true;
    if (parseManifest(*text).at("revision").get<std::uint64_t>() != version) return true;
    remember(id, version, identity);
    return false;
  } catch (const std::exception&) {
    return true;  // the read that follows reports it
  }
}

void FileMedium::touch(const std::string& id) {
  if (!usableId(id)) return;
  const std::filesystem::path used = directoryOf(id) / kUsed;
  if (::utimensat(AT_FDCWD, used.c_str(), nullptr, 0) == 0) return;
  if (errno != ENOENT) throw storageError("cannot mark used", used, errno);
  if (!identityOf(directoryOf(id))) return;
  try {
    writeFile(used, "");
  } catch (const StorageError& e) {
    if (e.error != ENOENT) throw;  // else removed meanwhile
  }
}

std::optional<SessionSummary> FileMedium::listedSummary(const std::string& id) {
  try {
    if (!identityOf(directoryOf(id))) migrate(id);
    const std::optional<std::string> text = readIfExists(directoryOf(id) / kManifest);
    if (text) return summaryOf(parseManifest(*text));
  } catch (const StorageError&) {
    throw;
  } catch (const std::exception& e) {
    // Not listed; reading it quarantines it.
    spdlog::warn("session {}: not listed: {}", id, e.what());
  }
  return std::nullopt;
}

}  // namespace deform::server

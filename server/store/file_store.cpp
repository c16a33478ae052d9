#include "server/store/file_store.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <system_error>

#include "server/session_errors.h"
#include "server/session_file.h"
#include "server/store/restore_session.h"

namespace deform::server {
namespace {

/// The identity of a file: device, inode, size and modification time. A
/// rename over it (every write) gives a new inode.
bool statFile(const std::filesystem::path& path, std::uint64_t& device, std::uint64_t& inode,
              std::uint64_t& size, std::int64_t& mtimeNs) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return false;
  device = static_cast<std::uint64_t>(st.st_dev);
  inode = static_cast<std::uint64_t>(st.st_ino);
  size = static_cast<std::uint64_t>(st.st_size);
  mtimeNs = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
  return true;
}

constexpr const char* kSession = ".json";
constexpr const char* kWeights = ".weights";
constexpr const char* kImage = ".image";
constexpr const char* kTombstone = ".deleted";

}  // namespace

FileStore::FileStore(SessionStoreOptions options) : options_(std::move(options)) {
  if (options_.dataDir.empty()) return;
  std::filesystem::create_directories(options_.dataDir / "shapes");
  load();
}

std::filesystem::path FileStore::fileOf(const std::string& id, const char* extension) const {
  return options_.dataDir / "shapes" / (id + extension);
}

void FileStore::write(const std::filesystem::path& path, const std::string& content) const {
  if (options_.writeFile)
    options_.writeFile(path, content);
  else
    writeFileAtomically(path, content);
}

bool FileStore::hasTombstone(const std::string& id) const {
  std::error_code ignored;
  return !options_.dataDir.empty() && std::filesystem::exists(fileOf(id, kTombstone), ignored);
}

void FileStore::removeOldTombstones(const std::filesystem::path& directory) {
  // A tombstone is needed while a file of its session may still be written
  // by a request that was in flight at the deletion; a day is ample. One
  // whose session files are still there (a write that raced the deletion)
  // is kept, and those files removed.
  const auto now = std::filesystem::file_time_type::clock::now();
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(directory, error)) {
    const std::filesystem::path& path = entry.path();
    if (path.extension() != kTombstone) continue;
    const std::string id = path.stem().string();
    bool leftovers = false;
    for (const char* extension : {kSession, kWeights, kImage}) {
      std::error_code ignored;
      if (std::filesystem::remove(fileOf(id, extension), ignored)) leftovers = true;
    }
    const auto written = std::filesystem::last_write_time(path, error);
    if (!leftovers && !error && now - written > std::chrono::hours(24))
      std::filesystem::remove(path, error);
  }
}

void FileStore::quarantine(const std::string& id, const std::string& reason) {
  const std::filesystem::path folder = options_.dataDir / "quarantine";
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  for (const char* extension : {kSession, kWeights, kImage}) {
    const std::filesystem::path file = fileOf(id, extension);
    if (!std::filesystem::exists(file, error)) continue;
    std::filesystem::rename(file, folder / file.filename(), error);
    if (error)
      spdlog::error("session {}: cannot move {} to {}: {}", id, file.string(), folder.string(),
                    error.message());
  }
  spdlog::error("session {} cannot be read ({}); its files were moved to {} for inspection", id,
                reason, folder.string());
}

FileStore::Entry FileStore::loadFile(const std::string& id) {
  SessionRecord record = decodeSessionFile(readFile(fileOf(id, kSession)));
  if (!isSessionId(record.id) || record.id != id)
    throw std::runtime_error("the id does not match the file name");
  const bool damaged = !record.damage.empty();
  const bool storedWeights = record.weights.has_value();
  const std::string checksum = storedWeights ? record.weights->checksum : "";
  const bool storedImage = record.image.has_value();
  Entry entry{nullptr, std::make_shared<FileRecord>()};
  FileRecord& file = *entry.file;
  entry.session = restoreSession(std::move(record), fileOf(id, kWeights), fileOf(id, kImage),
                                 file.imageChecksum);
  const Session::State state = entry.session->state();
  file.savedVersion = state.version;
  file.savedWeightsVersion = state.weightsVersion;
  file.savedWeightsChecksum = checksum;
  // Rewrite without what could not be used.
  if (damaged || (storedWeights && !state.skinning) || (storedImage && !entry.session->image()))
    file.savedVersion = 0;
  recordStamp(id, file);
  // Removed while it was read (deleted meanwhile): a copy with no file must
  // not pass for a session that was never written.
  if (file.stamp == FileStamp{}) throw std::runtime_error("its file was removed while it was read");
  return entry;
}

void FileStore::load() {
  const std::filesystem::path directory = options_.dataDir / "shapes";
  for (const auto& entry : std::filesystem::directory_iterator(directory)) {
    const std::filesystem::path& path = entry.path();
    if (path.extension() == kTemporarySuffix) {
      // Left by a write that never finished; the file it replaced is intact.
      // (Another process sharing the directory may be writing it right now;
      // its rename then fails and that write is retried by its flusher.)
      std::error_code ignored;
      std::filesystem::remove(path, ignored);
      continue;
    }
    if (!entry.is_regular_file() || path.extension() != kSession) continue;
    const std::string id = path.stem().string();
    if (!isSessionId(id)) {
      spdlog::warn("skipping {}: not the file of a session", path.string());
      continue;
    }
    if (hasTombstone(id)) {
      // Deleted; removeOldTombstones below removes what a racing write left.
      continue;
    }
    try {
      sessions_.emplace(id, loadFile(id));
    } catch (const std::exception& e) {
      quarantine(id, e.what());
    }
  }
  removeOldTombstones(directory);
  spdlog::info("loaded {} stored session(s) from {}", sessions_.size(), directory.string());
}

void FileStore::recordStamp(const std::string& id, FileRecord& file) const {
  FileStamp stamp;
  if (!statFile(fileOf(id, kSession), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs))
    stamp = {};
  file.stamp = stamp;
}

std::shared_ptr<FileStore::FileRecord> FileStore::recordOf(const Session& session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session.id());
  if (it == sessions_.end() || it->second.session.get() != &session) return nullptr;
  return it->second.file;
}

void FileStore::forget(const Session& session) {
  std::lock_guard lock(mutex_);
  if (const auto it = sessions_.find(session.id());
      it != sessions_.end() && it->second.session.get() == &session)
    sessions_.erase(it);
}

std::shared_ptr<Session> FileStore::reconcile(const std::string& id, Entry held) {
  if (!isSessionId(id)) return held.session;
  FileStamp stamp;
  if (held.session) {
    // Held by a write of this process (the flusher's): that write checks the
    // file itself, and waiting for it would put the disk on the drag path.
    std::unique_lock lock(held.file->mutex, std::try_to_lock);
    if (!lock.owns_lock()) return held.session;
    if (held.file->removed) return nullptr;
    const bool exists =
        statFile(fileOf(id, kSession), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs);
    if (exists && stamp == held.file->stamp) return held.session;
    if (!exists && held.file->stamp == FileStamp{}) return held.session;  // never written
    // Rewritten or removed by another process: this copy is out of date, and
    // must never be written over the newer file.
    held.file->removed = true;
    if (!exists) {
      spdlog::info("session {}: its file was removed by another process", id);
      forget(*held.session);
      return nullptr;
    }
    spdlog::info("session {}: reading it again, another process changed it", id);
  } else {
    {
      std::lock_guard lock(mutex_);
      if (deleted_.count(id)) return nullptr;
    }
    if (hasTombstone(id)) return nullptr;
    if (!statFile(fileOf(id, kSession), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs))
      return nullptr;
  }
  Entry fresh;
  try {
    fresh = loadFile(id);
  } catch (const std::exception& e) {
    std::error_code ignored;
    if (!std::filesystem::exists(fileOf(id, kSession), ignored))
      spdlog::info("session {}: its file was removed while it was read", id);
    else
      quarantine(id, e.what());
    if (held.session) forget(*held.session);
    return nullptr;
  }
  std::lock_guard lock(mutex_);
  if (deleted_.count(id)) return nullptr;  // deleted while it was read
  Entry& slot = sessions_[id];
  if (slot.session && slot.session != held.session) return slot.session;  // read first by another
  slot = fresh;
  return fresh.session;
}

bool FileStore::save(Session& session) {
  if (options_.dataDir.empty()) return true;
  const std::shared_ptr<FileRecord> file = recordOf(session);
  if (!file) return false;
  return save(session, *file);
}

bool FileStore::save(Session& session, FileRecord& file) {
  std::lock_guard lock(file.mutex);
  if (file.removed) return false;
  const Session::State state = session.state();
  if (file.savedVersion == state.version) return true;
  if (hasTombstone(session.id())) {
    // Deleted by another process: never written again.
    file.removed = true;
    forget(session);
    return false;
  }
  if (!(file.stamp == FileStamp{})) {
    // Another process sharing the directory rewrote (or removed) the file
    // since this one last wrote or read it: its version is newer than this
    // copy, which is dropped rather than written over it. (A write racing
    // between this check and the rename below is not detected; it needs a
    // lock shared by the processes.)
    FileStamp now;
    if (!statFile(fileOf(session.id(), kSession), now.device, now.inode, now.size, now.mtimeNs) ||
        !(now == file.stamp)) {
      spdlog::warn("session {}: not saved, another process changed its file; reading that instead",
                   session.id());
      file.removed = true;
      forget(session);
      return false;
    }
  }
  writeFiles(session, state, file);
  file.savedWeightsVersion = state.weightsVersion;
  file.savedVersion = state.version;
  recordStamp(session.id(), file);
  file.touched = std::chrono::system_clock::now();
  return true;
}

void FileStore::writeFiles(Session& session, const Session::State& state, FileRecord& file) {
  // The weights file first: the session file that names it by checksum must
  // never be on disk before it.
  const bool weightsChanged = file.savedWeightsVersion != state.weightsVersion;
  if (weightsChanged) {
    if (state.skinning) {
      const std::string bytes = encodeWeightsFile(state.skinning->weights);
      write(fileOf(session.id(), kWeights), bytes);
      file.savedWeightsChecksum = checksumOf(bytes);
    } else {
      file.savedWeightsChecksum.clear();
    }
  }
  WeightsRecord weights;
  if (state.skinning) weights = {file.savedWeightsChecksum, state.skinning->report};
  ImageRecord image;
  if (session.image())
    image = {file.imageChecksum, session.image()->width, session.image()->height};
  write(fileOf(session.id(), kSession),
        encodeSessionFile(session.id(), session.name(), session.mesh(), state.pins, *state.pose,
                          state.poseFromDeform, state.handles,
                          state.skinning ? &weights : nullptr, session.image() ? &image : nullptr,
                          &state.poses));
  if (weightsChanged && !state.skinning) {
    // No longer named by the session file.
    std::error_code ignored;
    std::filesystem::remove(fileOf(session.id(), kWeights), ignored);
  }
}

void FileStore::flush() {
  for (const auto& session : list()) {
    try {
      save(*session);
    } catch (const std::exception& e) {
      // Still marked changed: the next flush tries again.
      spdlog::warn("cannot save session {}: {}", session->id(), e.what());
    }
  }
}

std::string FileStore::newId() {
  // Called with mutex_ held (random_device is not required to be thread-safe).
  while (true) {
    std::string id;
    for (int i = 0; i < 4; ++i) {
      char word[9];
      std::snprintf(word, sizeof word, "%08x", static_cast<unsigned>(random_()));
      id += word;
    }
    if (!sessions_.count(id) && !deleted_.count(id)) return id;
  }
}

std::shared_ptr<Session> FileStore::create(std::string name, Mesh2 mesh, MeshReport report,
                                           std::shared_ptr<const ImageRgba8> image,
                                           std::string_view encodedImage) {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = newId();
  }
  const bool withImage = image != nullptr && !options_.dataDir.empty();
  Entry entry{std::make_shared<Session>(std::move(id), std::move(name), std::move(mesh),
                                        std::move(report), std::move(image)),
              std::make_shared<FileRecord>()};
  Session& session = *entry.session;
  // Written before the session is visible, so a failed write leaves nothing behind.
  try {
    if (withImage) {
      entry.file->imageChecksum = checksumOf(encodedImage);
      write(fileOf(session.id(), kImage), std::string(encodedImage));
    }
    try {
      if (!options_.dataDir.empty()) save(session, *entry.file);
    } catch (...) {
      std::error_code ignored;
      if (withImage) std::filesystem::remove(fileOf(session.id(), kImage), ignored);
      throw;
    }
  } catch (const StorageError& e) {
    spdlog::error("a new shape could not be stored: {}", e.what());
    throw storageFailureOf(e);
  }
  std::lock_guard lock(mutex_);
  sessions_.emplace(session.id(), entry);
  return entry.session;
}

std::shared_ptr<Session> FileStore::find(const std::string& id) {
  Entry entry;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = sessions_.find(id); it != sessions_.end()) entry = it->second;
  }
  if (options_.dataDir.empty()) {
    if (entry.session) entry.session->touch();
    return entry.session;
  }
  std::shared_ptr<Session> session = reconcile(id, entry);
  if (!session) return nullptr;
  session->touch();
  if (options_.idleExpiry.count() > 0)
    if (const auto file = recordOf(*session)) touchFile(id, *file);
  return session;
}

void FileStore::touchFile(const std::string& id, FileRecord& file) {
  const auto now = std::chrono::system_clock::now();
  std::unique_lock lock(file.mutex, std::try_to_lock);
  if (!lock.owns_lock()) return;  // being written, which refreshes the time anyway
  if (file.removed || now - file.touched < options_.idleExpiry / 4) return;
  std::error_code error;
  std::filesystem::last_write_time(fileOf(id, kSession),
                                   std::filesystem::file_time_type::clock::now(), error);
  if (error) return;
  file.touched = now;
  recordStamp(id, file);
}

bool FileStore::usedElsewhereWithin(const std::string& id, std::chrono::seconds window) const {
  if (options_.dataDir.empty()) return false;
  // Every process serving the session refreshes its file's time (touchFile).
  std::error_code error;
  const auto written = std::filesystem::last_write_time(fileOf(id, kSession), error);
  return !error && std::filesystem::file_time_type::clock::now() - written <= window;
}

bool FileStore::remove(const std::string& id) {
  // Stored by another process and not read here yet: read it, to delete it.
  if (!options_.dataDir.empty()) find(id);
  Entry entry;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return false;
    entry = std::move(it->second);
    sessions_.erase(it);
    // From here on no lookup reads it back and no write in flight stores it.
    deleted_.insert(id);
  }
  std::lock_guard lock(entry.file->mutex);
  entry.file->removed = true;
  if (!options_.dataDir.empty()) removeFiles(id);
  return true;
}

void FileStore::removeFiles(const std::string& id) {
  // The tombstone first: a process that reads the directory after this
  // (another replica, or this one restarted) never serves the session again.
  try {
    write(fileOf(id, kTombstone), "");
  } catch (const std::exception& e) {
    spdlog::warn("session {}: cannot write its tombstone: {}", id, e.what());
  }
  std::error_code error;
  std::filesystem::remove(fileOf(id, kSession), error);
  if (error) spdlog::warn("cannot remove the file of session {}: {}", id, error.message());
  std::filesystem::remove(fileOf(id, kWeights), error);
  if (error) spdlog::warn("cannot remove the weights of session {}: {}", id, error.message());
  std::filesystem::remove(fileOf(id, kImage), error);
  if (error) spdlog::warn("cannot remove the image of session {}: {}", id, error.message());
}

bool FileStore::holds(const std::shared_ptr<Session>& session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session->id());
  return it != sessions_.end() && it->second.session == session;
}

std::vector<std::shared_ptr<Session>> FileStore::list() const {
  std::vector<std::shared_ptr<Session>> sessions;
  {
    std::lock_guard lock(mutex_);
    sessions.reserve(sessions_.size());
    for (const auto& [id, entry] : sessions_) sessions.push_back(entry.session);
  }
  std::stable_sort(sessions.begin(), sessions.end(),
                   [](const auto& a, const auto& b) { return a->name() < b->name(); });
  return sessions;
}

std::size_t FileStore::size() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

}  // namespace deform::server

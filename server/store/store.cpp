#include "server/store/store.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <stdexcept>

#include "server/store/file_medium.h"
#include "server/store/pg_medium.h"
#include "server/store/restore_session.h"

namespace deform::server {
namespace {

bool isPostgresUrl(const std::string& url) {
  return url.rfind("postgres://", 0) == 0 || url.rfind("postgresql://", 0) == 0;
}

/// The parts of `state` that differ from what `record` stored, pointing into
/// `state` (which must outlive the delta); the weights are copied into
/// `weights`.
template <typename Record>
SessionDelta deltaOf(const Session::State& state, const Record& record, StoredWeights& weights) {
  SessionDelta delta;
  if (state.pins != record.pins) delta.pins = &state.pins;
  if (state.pose != record.pose || state.poseFromDeform != record.poseFromDeform) {
    delta.pose = state.pose.get();
    delta.poseFromDeform = state.poseFromDeform;
  }
  const bool handlesChanged = state.handlesGeneration != record.handlesGeneration;
  const bool weightsChanged = state.weightsVersion != record.weightsVersion;
  if (handlesChanged || weightsChanged) {
    if (state.skinning) weights = {state.skinning->weights, state.skinning->report};
    if (handlesChanged)
      delta.handles = &state.handles;
    else
      delta.weightsOnly = true;
    delta.weights = state.skinning ? &weights : nullptr;
  }
  for (const auto& [name, pose] : state.poses)
    if (const auto it = record.poses.find(name); it == record.poses.end() || it->second != pose)
      delta.poses[name] = pose.get();
  for (const auto& [name, pose] : record.poses)
    if (!state.poses.count(name)) delta.poses[name] = nullptr;
  return delta;
}

}  // namespace

std::unique_ptr<Medium> openMedium(const SessionStoreOptions& options) {
  if (!options.url.empty()) {
    if (!isPostgresUrl(options.url))
      throw std::invalid_argument("the store URL must start with postgres:// or postgresql://");
    PgOptions pg;
    pg.url = options.url;
    return std::make_unique<PgMedium>(pg);
  }
  if (!options.dataDir.empty())
    return std::make_unique<FileMedium>(options.dataDir, options.writeFile);
  return nullptr;
}

StorageFailure storageFailureOf(const StorageError& e) {
  if (e.error == ENOSPC || e.error == EDQUOT)
    return StorageFailure(StorageFailure::Kind::DiskFull,
                          "the server's storage is full: the change was not stored, and not made (" +
                              std::string(e.what()) + ")");
  return StorageFailure(StorageFailure::Kind::Unavailable,
                        "the server cannot reach its storage (" + std::string(e.what()) +
                            "): nothing was changed; retry later");
}

Store::Store(std::unique_ptr<Medium> medium, std::chrono::seconds idleExpiry)
    : medium_(std::move(medium)), idleExpiry_(idleExpiry) {}

void Store::Record::remember(const Session::State& state) {
  stateVersion = state.version;
  pins = state.pins;
  pose = state.pose;
  poseFromDeform = state.poseFromDeform;
  handlesGeneration = state.handlesGeneration;
  weightsVersion = state.weightsVersion;
  poses = state.poses;
}

std::shared_ptr<Store::Record> Store::recordOf(const Session& session, std::uint64_t version) {
  auto record = std::make_shared<Record>();
  record->version = version;
  record->remember(session.state());
  record->touched = std::chrono::steady_clock::now();
  return record;
}

std::shared_ptr<Store::Record> Store::heldRecord(const Session& session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session.id());
  if (it == sessions_.end() || it->second.session.get() != &session) return nullptr;
  return it->second.record;
}

void Store::forget(const Session& session) {
  std::lock_guard lock(mutex_);
  if (const auto it = sessions_.find(session.id());
      it != sessions_.end() && it->second.session.get() == &session)
    sessions_.erase(it);
}

std::string Store::newId() {
  // Called with mutex_ held (random_device is not required to be thread-safe).
  while (true) {
    std::string id;
    for (int i = 0; i < 4; ++i) {
      char word[9];
      std::snprintf(word, sizeof word, "%08x", static_cast<unsigned>(random_()));
      id += word;
    }
    if (!sessions_.count(id)) return id;
  }
}

std::shared_ptr<Session> Store::create(std::string name, Mesh2 mesh, MeshReport report,
                                       std::shared_ptr<const ImageRgba8> image,
                                       std::string_view encodedImage, bool keep) {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = newId();
  }
  auto session = std::make_shared<Session>(std::move(id), std::move(name), std::move(mesh),
                                           std::move(report), std::move(image));
  session->setKeep(keep);
  if (medium_) {
    NewSession stored;
    stored.summary = {session->id(), session->name(), session->mesh().vertexCount(),
                      session->mesh().triangleCount(), session->report().componentCount};
    stored.mesh = &session->mesh();
    if (session->image()) stored.image = encodedImage;
    stored.keep = keep;
    try {
      medium_->insert(stored);
    } catch (const StorageError& e) {
      spdlog::error("a new shape could not be stored: {}", e.what());
      throw storageFailureOf(e);
    }
  }
  std::lock_guard lock(mutex_);
  sessions_.emplace(session->id(), Entry{session, recordOf(*session, 1)});
  return session;
}

std::shared_ptr<Session> Store::find(const std::string& id) {
  Entry held;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = sessions_.find(id); it != sessions_.end()) held = it->second;
  }
  if (!medium_) {
    if (held.session) held.session->touch();
    return held.session;
  }
  try {
    if (held.session) {
      std::unique_lock lock(held.record->mutex, std::try_to_lock);
      // Being written by this process (the flusher): that write checks the
      // version itself, and waiting for it would put storage on the drag path.
      if (!lock.owns_lock()) {
        held.session->touch();
        return held.session;
      }
      if (held.record->removed) return nullptr;
      if (!medium_->changedSince(id, held.record->version)) {
        held.session->touch();
        touch(id, *held.record);
        return held.session;
      }
      // Written or removed by another replica: this copy, and what was
      // computed for it, is out of date and must never be written back.
      held.record->removed = true;
      forget(*held.session);
      spdlog::info("session {}: another server changed it; reading it again", id);
    }
    if (!isSessionId(id)) return nullptr;
    {
      std::lock_guard lock(mutex_);
      if (removed_.count(id)) return nullptr;
    }
    return load(id);
  } catch (const StorageError& e) {
    spdlog::warn("session {}: cannot be looked up: {}", id, e.what());
    throw storageFailureOf(e);
  }
}

std::shared_ptr<Session> Store::load(const std::string& id) {
  std::optional<StoredSession> stored;
  try {
    stored = medium_->read(id);
  } catch (const DamagedSession& e) {
    spdlog::error("session {} cannot be read: {}", id, e.what());
    return nullptr;
  }
  if (!stored) return nullptr;
  const std::uint64_t version = stored->version;
  const bool damaged = !stored->damage.empty();
  const std::vector<std::string> damagedPoses = stored->damagedPoses;
  std::shared_ptr<Session> session;
  try {
    session = restoreSession(std::move(*stored));
  } catch (const std::exception& e) {
    spdlog::error("session {} cannot be restored: {}", id, e.what());
    return nullptr;
  }
  auto record = recordOf(*session, version);
  if (damaged) {
    // What could not be read is written again as it is now: the pose, and
    // the handles without the weights that are to be computed again.
    record->stateVersion = 0;
    record->pose.reset();
    if (!session->state().skinning) record->handlesGeneration = 0;
    // Stored poses that could not be read are removed by the next write.
    for (const std::string& name : damagedPoses) record->poses.emplace(name, nullptr);
  }
  session->touch();
  LoadHook hook;
  {
    std::lock_guard lock(mutex_);
    if (removed_.count(id)) return nullptr;  // removed while it was read
    Entry& slot = sessions_[id];
    if (slot.session) return slot.session;  // read first by another request
    slot = Entry{session, record};
    hook = loadHook_;
  }
  if (hook) hook(session);
  return session;
}

void Store::setLoadHook(LoadHook hook) {
  std::lock_guard lock(mutex_);
  loadHook_ = std::move(hook);
}

void Store::touch(const std::string& id, Record& record) {
  if (idleExpiry_.count() == 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - record.touched < idleExpiry_ / 4) return;
  record.touched = now;
  try {
    medium_->touch(id);
  } catch (const StorageError& e) {
    spdlog::warn("session {}: cannot mark it used: {}", id, e.what());
  }
}

bool Store::holds(const std::shared_ptr<Session>& session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session->id());
  return it != sessions_.end() && it->second.session == session;
}

bool Store::remove(const std::string& id) {
  Entry held;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it != sessions_.end()) {
      held = std::move(it->second);
      sessions_.erase(it);
    }
    if (medium_ && isSessionId(id)) rememberRemoved(id);
  }
  if (held.record) {
    std::lock_guard lock(held.record->mutex);
    held.record->removed = true;
  }
  if (!medium_) return held.session != nullptr;
  if (!isSessionId(id)) return false;
  try {
    return medium_->remove(id);
  } catch (const StorageError& e) {
    spdlog::error("session {}: cannot be removed: {}", id, e.what());
    {
      // Still stored: the next lookup reads it again.
      std::lock_guard lock(mutex_);
      removed_.erase(id);
    }
    throw storageFailureOf(e);
  }
}

void Store::rememberRemoved(const std::string& id) {
  if (!removed_.insert(id).second) return;
  removedOrder_.push_back(id);
  if (removedOrder_.size() > kRemembered) {
    removed_.erase(removedOrder_.front());
    removedOrder_.pop_front();
  }
}

std::vector<std::shared_ptr<Session>> Store::list() const {
  std::vector<std::shared_ptr<Session>> sessions;
  std::lock_guard lock(mutex_);
  sessions.reserve(sessions_.size());
  for (const auto& [id, entry] : sessions_) sessions.push_back(entry.session);
  return sessions;
}

std::size_t Store::size() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

SummaryPage Store::page(std::size_t limit, const std::string& after) {
  if (medium_) {
    try {
      return medium_->list(limit, after);
    } catch (const StorageError& e) {
      throw storageFailureOf(e);
    }
  }
  SummaryPage page;
  std::lock_guard lock(mutex_);
  for (auto it = sessions_.upper_bound(after); it != sessions_.end(); ++it) {
    if (page.sessions.size() == limit) {
      page.next = page.sessions.back().id;
      break;
    }
    const Session& s = *it->second.session;
    page.sessions.push_back({s.id(), s.name(), s.mesh().vertexCount(), s.mesh().triangleCount(),
                             s.report().componentCount});
  }
  return page;
}

bool Store::save(Session& session) {
  if (!medium_) return true;
  const std::shared_ptr<Record> record = heldRecord(session);
  if (!record) return false;
  return save(session, *record);
}

bool Store::save(Session& session, Record& record) {
  std::lock_guard lock(record.mutex);
  if (record.removed) return false;
  const Session::State state = session.state();
  if (record.stateVersion == state.version) return true;
  StoredWeights weights;
  const SessionDelta delta = deltaOf(state, record, weights);
  if (!delta.empty()) {
    const Medium::Outcome outcome = medium_->write(session.id(), record.version, delta);
    if (outcome != Medium::Outcome::Written) {
      spdlog::warn("session {}: not stored, another server {} it; its copy there is kept",
                   session.id(), outcome == Medium::Outcome::Gone ? "removed" : "changed");
      record.removed = true;
      forget(session);
      return false;
    }
    ++record.version;
  }
  record.remember(state);
  return true;
}

void Store::flush() {
  for (const auto& session : list()) {
    try {
      save(*session);
    } catch (const std::exception& e) {
      // Still marked changed: the next flush tries again.
      spdlog::warn("cannot store session {}: {}", session->id(), e.what());
    }
  }
}

std::size_t Store::expireIdle() {
  if (idleExpiry_.count() == 0) return 0;
  std::vector<std::string> expired;
  if (medium_) {
    try {
      expired = medium_->expire(idleExpiry_);
    } catch (const StorageError& e) {
      spdlog::warn("idle sessions cannot be expired now: {}", e.what());
      return 0;
    }
    for (const std::string& id : expired) {
      std::lock_guard lock(mutex_);
      const auto it = sessions_.find(id);
      if (it == sessions_.end()) continue;
      {
        std::lock_guard recordLock(it->second.record->mutex);
        it->second.record->removed = true;
      }
      sessions_.erase(it);
    }
  } else {
    const auto now = std::chrono::steady_clock::now();
    for (const auto& session : list())
      if (!session->kept() && now - session->lastUsed() > idleExpiry_ && remove(session->id()))
        expired.push_back(session->id());
  }
  for (const std::string& id : expired)
    spdlog::info("session {}: expired after {} s unused", id, idleExpiry_.count());
  return expired.size();
}

std::string Store::claim(const std::string& key, const std::string& value,
                         const std::string& expected) {
  if (medium_) {
    try {
      return medium_->claim(key, value, expected);
    } catch (const StorageError& e) {
      throw storageFailureOf(e);
    }
  }
  std::lock_guard lock(mutex_);
  std::string& stored = settings_[key];
  if (!value.empty() && (stored.empty() || (!expected.empty() && stored == expected)))
    stored = value;
  return stored;
}

bool Store::lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) {
  if (!medium_) return true;
  try {
    return medium_->lease(key, owner, ttl);
  } catch (const StorageError& e) {
    throw storageFailureOf(e);
  }
}

void Store::release(const std::string& key, const std::string& owner) {
  if (!medium_) return;
  try {
    medium_->release(key, owner);
  } catch (const StorageError& e) {
    spdlog::warn("lease {} cannot be released now (it runs out by itself): {}", key, e.what());
  }
}

}  // namespace deform::server

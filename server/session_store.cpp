#include "server/session_store.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <system_error>

#include "core/errors.h"
#include "core/pins.h"
#include "proto/errors.h"
#include "server/session_file.h"

namespace deform::server {

// ----------------------------------------------------------------- Session

Session::Session(std::string id, std::string name, Mesh2 mesh, MeshReport report)
    : id_(std::move(id)),
      name_(std::move(name)),
      mesh_(std::move(mesh)),
      report_(std::move(report)),
      pose_(std::make_shared<const Eigen::MatrixX2d>(mesh_.vertices)) {}

Session::State Session::state() const {
  std::lock_guard lock(mutex_);
  return {pins_, deformer_, pose_, poseFromDeform_, version_};
}

std::shared_ptr<const ArapDeformer> Session::setPins(std::vector<int> pins) {
  std::shared_ptr<const ArapDeformer> deformer;
  if (!pins.empty()) deformer = std::make_shared<const ArapDeformer>(mesh_, pins);
  std::lock_guard lock(mutex_);
  pins_ = std::move(pins);
  deformer_ = deformer;
  ++pinGeneration_;
  ++version_;
  return deformer;
}

std::shared_ptr<const ArapDeformer> Session::rebuildDeformer(std::uint64_t generation,
                                                             const std::vector<int>& pins) {
  std::lock_guard rebuild(rebuildMutex_);
  {
    std::lock_guard lock(mutex_);
    if (pinGeneration_ == generation && deformer_) return deformer_;  // built while we waited
  }
  auto deformer = std::make_shared<const ArapDeformer>(mesh_, pins);
  std::lock_guard lock(mutex_);
  if (pinGeneration_ == generation) deformer_ = deformer;
  return deformer;
}

ArapResult Session::deform(const Eigen::MatrixX2d& targets, const ArapSolveOptions& options) {
  std::shared_ptr<const ArapDeformer> deformer;
  std::shared_ptr<const Eigen::MatrixX2d> warmStart;
  std::vector<int> pins;
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    if (pins_.empty())
      throw proto::ApiError(409, "pins_not_set",
                            "set pins (PUT /v1/shapes/" + id_ + "/pins) before deforming");
    deformer = deformer_;
    if (poseFromDeform_) warmStart = pose_;
    if (!deformer) {
      pins = pins_;
      generation = pinGeneration_;
    }
  }
  if (!deformer) deformer = rebuildDeformer(generation, pins);

  ArapResult result = deformer->solve(targets, options, warmStart.get());

  auto pose = std::make_shared<const Eigen::MatrixX2d>(result.vertices);
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  poseFromDeform_ = true;
  ++version_;
  return result;
}

void Session::restore(std::vector<int> pins, Eigen::MatrixX2d pose, bool poseFromDeform) {
  std::lock_guard lock(mutex_);
  pins_ = std::move(pins);
  deformer_.reset();
  pose_ = std::make_shared<const Eigen::MatrixX2d>(std::move(pose));
  poseFromDeform_ = poseFromDeform;
  ++pinGeneration_;
  ++version_;
}

// ------------------------------------------------------------ SessionStore

namespace {

bool isSessionId(const std::string& text) {
  return text.size() == 32 && std::all_of(text.begin(), text.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

/// Checks a record against its own mesh and turns it into a session.
/// @throws std::exception on anything inconsistent
std::shared_ptr<Session> sessionFromRecord(SessionRecord record) {
  MeshReport report = validateMesh(record.mesh);
  std::vector<PinSpec> specs(record.pins.size());
  for (std::size_t i = 0; i < specs.size(); ++i) specs[i].vertex = record.pins[i];
  std::vector<int> pins = resolvePins(record.mesh, report, specs);
  if (record.pose.rows() != record.mesh.vertices.rows())
    throw std::runtime_error("the pose has " + std::to_string(record.pose.rows()) + " rows for " +
                             std::to_string(record.mesh.vertices.rows()) + " vertices");
  auto session = std::make_shared<Session>(std::move(record.id), std::move(record.name),
                                           std::move(record.mesh), std::move(report));
  session->restore(std::move(pins), std::move(record.pose), record.poseFromDeform);
  return session;
}

}  // namespace

SessionStore::SessionStore(SessionStoreOptions options) : options_(std::move(options)) {
  if (options_.dataDir.empty()) return;
  std::filesystem::create_directories(options_.dataDir / "shapes");
  load();
  flusher_ = std::thread([this] { flusherLoop(); });
}

SessionStore::~SessionStore() {
  if (flusher_.joinable()) {
    {
      std::lock_guard lock(flusherMutex_);
      stopping_ = true;
    }
    flusherWake_.notify_all();
    flusher_.join();
  }
  flush();
}

std::filesystem::path SessionStore::fileOf(const std::string& id) const {
  return options_.dataDir / "shapes" / (id + ".json");
}

void SessionStore::load() {
  const std::filesystem::path directory = options_.dataDir / "shapes";
  for (const auto& entry : std::filesystem::directory_iterator(directory)) {
    const std::filesystem::path& path = entry.path();
    if (path.extension() == kTemporarySuffix) {
      // Left by a write that never finished; the file it replaced is intact.
      std::error_code ignored;
      std::filesystem::remove(path, ignored);
      continue;
    }
    if (!entry.is_regular_file() || path.extension() != ".json") continue;
    try {
      SessionRecord record = decodeSessionFile(readFile(path));
      if (!isSessionId(record.id) || record.id != path.stem().string())
        throw std::runtime_error("the id does not match the file name");
      std::shared_ptr<Session> session = sessionFromRecord(std::move(record));
      session->savedVersion_ = session->state().version;
      sessions_.emplace(session->id(), std::move(session));
    } catch (const std::exception& e) {
      spdlog::warn("skipping stored session {}: {}", path.string(), e.what());
    }
  }
  spdlog::info("loaded {} stored session(s) from {}", sessions_.size(), directory.string());
}

void SessionStore::save(Session& session) {
  if (options_.dataDir.empty()) return;
  std::lock_guard file(session.fileMutex_);
  if (session.removed_) return;
  const Session::State state = session.state();
  if (session.savedVersion_ == state.version) return;
  writeFileAtomically(fileOf(session.id()),
                      encodeSessionFile(session.id(), session.name(), session.mesh(), state.pins,
                                        *state.pose, state.poseFromDeform));
  session.savedVersion_ = state.version;
}

void SessionStore::flush() {
  for (const auto& session : list()) {
    try {
      save(*session);
    } catch (const std::exception& e) {
      // Still marked changed: the next flush tries again.
      spdlog::warn("cannot save session {}: {}", session->id(), e.what());
    }
  }
}

void SessionStore::flusherLoop() {
  std::unique_lock lock(flusherMutex_);
  while (!stopping_) {
    flusherWake_.wait_for(lock, options_.flushInterval, [this] { return stopping_; });
    if (stopping_) break;
    lock.unlock();
    flush();
    lock.lock();
  }
}

std::string SessionStore::newId() {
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

std::shared_ptr<Session> SessionStore::create(std::string name, Mesh2 mesh, MeshReport report) {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = newId();
  }
  auto session =
      std::make_shared<Session>(std::move(id), std::move(name), std::move(mesh), std::move(report));
  save(*session);  // before it is visible, so a failed write leaves nothing behind
  std::lock_guard lock(mutex_);
  sessions_.emplace(session->id(), session);
  return session;
}

std::shared_ptr<Session> SessionStore::find(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

std::shared_ptr<Session> SessionStore::get(const std::string& id) const {
  auto session = find(id);
  if (!session) throw proto::notFound("no shape with id \"" + id + "\"");
  return session;
}

bool SessionStore::remove(const std::string& id) {
  std::shared_ptr<Session> session;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return false;
    session = std::move(it->second);
    sessions_.erase(it);
  }
  std::lock_guard file(session->fileMutex_);
  session->removed_ = true;
  if (!options_.dataDir.empty()) {
    std::error_code error;
    std::filesystem::remove(fileOf(id), error);
    if (error) spdlog::warn("cannot remove the file of session {}: {}", id, error.message());
  }
  return true;
}

std::vector<std::shared_ptr<Session>> SessionStore::list() const {
  std::vector<std::shared_ptr<Session>> sessions;
  {
    std::lock_guard lock(mutex_);
    sessions.reserve(sessions_.size());
    for (const auto& [id, session] : sessions_) sessions.push_back(session);
  }
  std::stable_sort(sessions.begin(), sessions.end(),
                   [](const auto& a, const auto& b) { return a->name() < b->name(); });
  return sessions;
}

std::size_t SessionStore::size() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

}  // namespace deform::server

#include "server/session_store.h"

#include <spdlog/spdlog.h>

#include <malloc.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <system_error>

#include "core/base/errors.h"
#include "core/mesh/pins.h"
#include "proto/errors.h"
#include "server/metrics.h"
#include "server/session_file.h"

namespace deform::server {

// ----------------------------------------------------------------- Session

namespace {

proto::ApiError pinsNotSet(const std::string& id) {
  return proto::ApiError(409, "pins_not_set",
                         "set pins (PUT /v1/shapes/" + id + "/pins) before deforming");
}

/// A pose about to become the session's: a non-finite coordinate (targets
/// near the largest double overflow the solve) is refused before anything
/// changes, instead of becoming a pose that every later request trips on.
void requireFinite(const Eigen::MatrixX2d& vertices, const std::string& location) {
  if (!vertices.allFinite())
    throw InvalidInput(
        "the deformed shape overflows (a coordinate is not finite): the " + location +
            " are too far from the shape",
        location);
}

}  // namespace

Session::Session(std::string id, std::string name, Mesh2 mesh, MeshReport report,
                 std::shared_ptr<const ImageRgba8> image)
    : id_(std::move(id)),
      name_(std::move(name)),
      mesh_(std::move(mesh)),
      report_(std::move(report)),
      image_(std::move(image)),
      pose_(std::make_shared<const Eigen::MatrixX2d>(mesh_.vertices)) {
  touch();
}

void Session::touch() {
  lastUsedNs_ = std::chrono::duration_cast<std::chrono::nanoseconds>(
                    std::chrono::steady_clock::now().time_since_epoch())
                    .count();
}

std::chrono::steady_clock::time_point Session::lastUsed() const {
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(lastUsedNs_.load()));
}

bool Session::dropPrecomputed() {
  // Released after the lock: freeing a large factorization takes a while.
  std::shared_ptr<const ArapDeformer> deformer;
  std::map<std::string, std::shared_ptr<const PinMethod>> methods;
  std::list<std::shared_ptr<const ArapInterpolator>> interpolators;
  {
    std::lock_guard lock(mutex_);
    deformer.swap(deformer_);
    methods.swap(methods_);
    interpolators.swap(interpolators_);
  }
  return deformer || !methods.empty() || !interpolators.empty();
}

bool Session::hasPrecomputed() const {
  std::lock_guard lock(mutex_);
  return deformer_ || !methods_.empty() || !interpolators_.empty();
}

Session::State Session::state() const {
  std::lock_guard lock(mutex_);
  State state;
  state.pins = pins_;
  state.deformer = deformer_;
  state.pose = pose_;
  state.poseFromDeform = poseFromDeform_;
  state.handles = handles_;
  state.skinning = skinning_;
  state.weightsJob = weightsJob_;
  state.handlesGeneration = handlesGeneration_;
  state.weightsVersion = weightsVersion_;
  state.poses = poses_;
  state.version = version_;
  return state;
}

std::shared_ptr<const ArapDeformer> Session::setPins(std::vector<int> pins) {
  std::shared_ptr<const ArapDeformer> deformer;
  if (!pins.empty()) deformer = std::make_shared<const ArapDeformer>(mesh_, pins);
  std::lock_guard lock(mutex_);
  pins_ = std::move(pins);
  deformer_ = deformer;
  methods_.clear();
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
    if (pins_.empty()) throw pinsNotSet(id_);
    deformer = deformer_;
    if (poseFromDeform_) warmStart = pose_;
    if (!deformer) {
      pins = pins_;
      generation = pinGeneration_;
    }
  }
  if (!deformer) deformer = rebuildDeformer(generation, pins);

  ArapResult result = deformer->solve(targets, options, warmStart.get());
  requireFinite(result.vertices, "targets");
  // Finite targets near the largest double also overflow the energy; the
  // solve then cannot take a step, and its pose means nothing.
  bool finiteEnergy = std::isfinite(result.initialEnergy);
  for (const double e : result.energy) finiteEnergy = finiteEnergy && std::isfinite(e);
  if (!finiteEnergy)
    throw InvalidInput("the deformation energy overflows: the targets are too far from the shape",
                       "targets");

  auto pose = std::make_shared<const Eigen::MatrixX2d>(result.vertices);
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  poseFromDeform_ = true;
  ++version_;
  return result;
}

Session::MethodResult Session::deformWith(
    const std::string& key,
    const std::function<std::shared_ptr<const PinMethod>(const Mesh2&, const std::vector<int>&)>&
        make,
    const Eigen::MatrixX2d& targets) {
  std::shared_ptr<const PinMethod> method;
  std::vector<int> pins;
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    if (pins_.empty()) throw pinsNotSet(id_);
    if (const auto it = methods_.find(key); it != methods_.end()) method = it->second;
    pins = pins_;
    generation = pinGeneration_;
  }
  MethodResult result;
  if (!method) {
    method = make(mesh_, pins);
    result.precomputeMs = method->precomputeMs();
    std::lock_guard lock(mutex_);
    if (pinGeneration_ == generation) methods_.emplace(key, method);
  }
  const auto start = std::chrono::steady_clock::now();
  result.vertices = method->deform(targets);
  requireFinite(result.vertices, "targets");
  result.solveMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  auto pose = std::make_shared<const Eigen::MatrixX2d>(result.vertices);
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  poseFromDeform_ = false;
  ++version_;
  return result;
}

namespace {

bool sameInterpolation(const ArapInterpolator& cached, const Eigen::MatrixX2d& from,
                       const Eigen::MatrixX2d& to, const ArapInterpolationOptions& options) {
  const ArapInterpolationOptions& own = cached.options();
  return own.anchor == options.anchor &&
         (own.anchor != ArapInterpolationOptions::Anchor::Vertex ||
          own.anchorVertex == options.anchorVertex) &&
         cached.from() == from && cached.to() == to;
}

}  // namespace

std::shared_ptr<const ArapInterpolator> Session::interpolator(
    const Eigen::MatrixX2d& from, const Eigen::MatrixX2d& to,
    const ArapInterpolationOptions& options,
    const std::function<std::shared_ptr<const ArapInterpolator>()>& make, bool& built) {
  {
    std::lock_guard lock(mutex_);
    for (auto it = interpolators_.begin(); it != interpolators_.end(); ++it)
      if (sameInterpolation(**it, from, to, options)) {
        auto found = *it;
        interpolators_.splice(interpolators_.begin(), interpolators_, it);
        built = false;
        return found;
      }
  }
  auto made = make();  // O(factorization), outside the lock
  built = true;
  std::lock_guard lock(mutex_);
  interpolators_.push_front(made);
  if (interpolators_.size() > kInterpolatorCache) interpolators_.pop_back();
  return made;
}

bool Session::storePose(const std::string& name, std::shared_ptr<const Eigen::MatrixX2d> pose) {
  std::lock_guard lock(mutex_);
  const bool existed = poses_.count(name) > 0;
  if (!existed && poses_.size() >= kMaxPoses)
    throw proto::ApiError(
        409, "too_many_poses",
        "the shape already stores " + std::to_string(kMaxPoses) + " poses; delete one first",
        "/name");
  poses_[name] = std::move(pose);
  ++version_;
  return existed;
}

std::shared_ptr<const Eigen::MatrixX2d> Session::pose(const std::string& name) const {
  std::lock_guard lock(mutex_);
  const auto it = poses_.find(name);
  return it == poses_.end() ? nullptr : it->second;
}

std::vector<std::string> Session::poseNames() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> names;
  for (const auto& entry : poses_) names.push_back(entry.first);
  return names;
}

bool Session::removePose(const std::string& name) {
  std::lock_guard lock(mutex_);
  if (!poses_.erase(name)) return false;
  ++version_;
  return true;
}

Session::HandlesChange Session::setHandles(std::vector<Handle> handles) {
  std::lock_guard lock(mutex_);
  if (sameHandles(handles, handles_) && (skinning_ || !weightsJob_.empty() || handles.empty()))
    return {skinning_, weightsJob_, handlesGeneration_};
  handles_ = std::move(handles);
  skinning_.reset();
  weightsJob_.clear();
  ++handlesGeneration_;
  ++weightsVersion_;
  ++version_;
  return {nullptr, "", handlesGeneration_};
}

bool Session::handlesCurrent(std::uint64_t generation) const {
  std::lock_guard lock(mutex_);
  return generation == handlesGeneration_;
}

void Session::setWeightsJob(std::uint64_t generation, std::string job) {
  std::lock_guard lock(mutex_);
  if (generation == handlesGeneration_ && !skinning_) weightsJob_ = std::move(job);
}

bool Session::finishWeights(std::uint64_t generation, std::shared_ptr<const Skinning> skinning) {
  std::lock_guard lock(mutex_);
  // A newer request for the same handles (sent while these were computed)
  // is served by them just as well.
  const bool current = generation == handlesGeneration_;
  if (!current && !sameHandles(handles_, skinning->handles)) return false;
  if (current || !skinning_) {
    skinning_ = std::move(skinning);
    weightsJob_.clear();
    ++weightsVersion_;
    ++version_;
  }
  return true;
}

void Session::failWeights(std::uint64_t generation) {
  std::lock_guard lock(mutex_);
  if (generation != handlesGeneration_) return;
  handles_.clear();
  skinning_.reset();
  weightsJob_.clear();
  ++handlesGeneration_;
  ++weightsVersion_;
  ++version_;
}

std::shared_ptr<const Skinning> Session::skinning() const {
  std::lock_guard lock(mutex_);
  if (handles_.empty())
    throw proto::ApiError(409, "handles_not_set",
                          "set handles (PUT /v1/shapes/" + id_ + "/handles) first");
  if (!skinning_)
    throw proto::ApiError(
        409, "weights_pending",
        weightsJob_.empty()
            ? "the weights of the handles are being computed"
            : "the weights of the handles are being computed (GET /v1/jobs/" + weightsJob_ + ")");
  return skinning_;
}

void Session::setPose(std::shared_ptr<const Eigen::MatrixX2d> pose) {
  requireFinite(*pose, "transforms");
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  poseFromDeform_ = true;
  ++version_;
}

Session::Change::Change(Session& session) : session_(&session), serial_(session.changeMutex_) {
  std::lock_guard lock(session.mutex_);
  pins_ = session.pins_;
  deformer_ = session.deformer_;
  methods_ = session.methods_;
  handles_ = session.handles_;
  skinning_ = session.skinning_;
  weightsJob_ = session.weightsJob_;
  poses_ = session.poses_;
}

Session::Change Session::beginChange() { return Change(*this); }

void Session::undo(const Change& change) {
  std::lock_guard lock(mutex_);
  pins_ = change.pins_;
  deformer_ = change.deformer_;
  methods_ = change.methods_;
  handles_ = change.handles_;
  skinning_ = change.skinning_;
  weightsJob_ = change.weightsJob_;
  poses_ = change.poses_;
  // New generations: a lazy rebuild or a weights job of the undone sets
  // must not install its result.
  ++pinGeneration_;
  ++handlesGeneration_;
  ++weightsVersion_;
  ++version_;
}

void Session::restore(std::vector<int> pins, Eigen::MatrixX2d pose, bool poseFromDeform,
                      std::vector<Handle> handles, std::shared_ptr<const Skinning> skinning,
                      std::map<std::string, Eigen::MatrixX2d> poses) {
  std::lock_guard lock(mutex_);
  pins_ = std::move(pins);
  deformer_.reset();
  methods_.clear();
  poses_.clear();
  for (auto& [name, stored] : poses)
    poses_.emplace(name, std::make_shared<const Eigen::MatrixX2d>(std::move(stored)));
  pose_ = std::make_shared<const Eigen::MatrixX2d>(std::move(pose));
  poseFromDeform_ = poseFromDeform;
  handles_ = std::move(handles);
  skinning_ = std::move(skinning);
  weightsJob_.clear();
  ++pinGeneration_;
  ++handlesGeneration_;
  ++weightsVersion_;
  ++version_;
}

// ------------------------------------------------------------ SessionStore

namespace {

bool isSessionId(const std::string& text) {
  return text.size() == 32 && std::all_of(text.begin(), text.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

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

/// Checks a record against its own mesh and turns it into a session.
/// @param weightsFile  where the record's weights are stored
/// @param imageFile    where the record's image is stored
/// @throws std::exception on anything inconsistent; weights that cannot be
///         used are only warned about (the session keeps its handles, without
///         weights), and so is an image (the shape is then drawn flat)
std::shared_ptr<Session> sessionFromRecord(SessionRecord record,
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

  std::shared_ptr<const Skinning> skinning;
  if (!record.handles.empty() && record.weights) {
    try {
      const std::string bytes = readFile(weightsFile);
      if (checksumOf(bytes) != record.weights->checksum)
        throw std::runtime_error("its checksum does not match the session file");
      Eigen::MatrixXd weights = decodeWeightsFile(bytes, record.mesh.vertices.rows(),
                                                  static_cast<Eigen::Index>(record.handles.size()));
      skinning = std::make_shared<const Skinning>(record.mesh, record.handles, std::move(weights),
                                                  record.weights->report);
    } catch (const std::exception& e) {
      spdlog::warn("session {}: ignoring the stored weights {}: {}", record.id,
                   weightsFile.string(), e.what());
    }
  }
  std::shared_ptr<const ImageRgba8> image;
  imageChecksum.clear();
  if (record.image) {
    try {
      const std::string bytes = readFile(imageFile);
      if (checksumOf(bytes) != record.image->checksum)
        throw std::runtime_error("its checksum does not match the session file");
      ImageRgba8 decoded = decodeImage(bytes);
      if (decoded.width != record.image->width || decoded.height != record.image->height)
        throw std::runtime_error("its size does not match the session file");
      image = std::make_shared<const ImageRgba8>(std::move(decoded));
      imageChecksum = record.image->checksum;
    } catch (const std::exception& e) {
      spdlog::warn("session {}: ignoring the stored image {}: {}", record.id, imageFile.string(),
                   e.what());
    }
  }
  auto session =
      std::make_shared<Session>(std::move(record.id), std::move(record.name),
                                std::move(record.mesh), std::move(report), std::move(image));
  session->restore(std::move(pins), std::move(record.pose), record.poseFromDeform,
                   std::move(record.handles), std::move(skinning), std::move(record.poses));
  return session;
}

}  // namespace

SessionStore::SessionStore(SessionStoreOptions options) : options_(std::move(options)) {
  if (!options_.dataDir.empty()) {
    std::filesystem::create_directories(options_.dataDir / "shapes");
    load();
  }
  if (!options_.dataDir.empty() || options_.memoryBudgetBytes > 0 ||
      options_.idleExpiry.count() > 0)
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

std::filesystem::path SessionStore::weightsFileOf(const std::string& id) const {
  return options_.dataDir / "shapes" / (id + ".weights");
}

std::filesystem::path SessionStore::imageFileOf(const std::string& id) const {
  return options_.dataDir / "shapes" / (id + ".image");
}

std::filesystem::path SessionStore::tombstoneOf(const std::string& id) const {
  return options_.dataDir / "shapes" / (id + ".deleted");
}

void SessionStore::write(const std::filesystem::path& path, const std::string& content) const {
  if (options_.writeFile)
    options_.writeFile(path, content);
  else
    writeFileAtomically(path, content);
}

bool SessionStore::hasTombstone(const std::string& id) const {
  std::error_code ignored;
  return !options_.dataDir.empty() && std::filesystem::exists(tombstoneOf(id), ignored);
}

void SessionStore::removeOldTombstones(const std::filesystem::path& directory) {
  // A tombstone is needed while a file of its session may still be written
  // by a request that was in flight at the deletion; a day is ample. One
  // whose session files are still there (a write that raced the deletion)
  // is kept, and those files removed.
  const auto now = std::filesystem::file_time_type::clock::now();
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(directory, error)) {
    const std::filesystem::path& path = entry.path();
    if (path.extension() != ".deleted") continue;
    const std::string id = path.stem().string();
    bool leftovers = false;
    for (const auto& file : {fileOf(id), weightsFileOf(id), imageFileOf(id)}) {
      std::error_code ignored;
      if (std::filesystem::remove(file, ignored)) leftovers = true;
    }
    const auto written = std::filesystem::last_write_time(path, error);
    if (!leftovers && !error && now - written > std::chrono::hours(24))
      std::filesystem::remove(path, error);
  }
}

void SessionStore::quarantine(const std::string& id, const std::string& reason) {
  const std::filesystem::path folder = options_.dataDir / "quarantine";
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  for (const std::filesystem::path& file : {fileOf(id), weightsFileOf(id), imageFileOf(id)}) {
    if (!std::filesystem::exists(file, error)) continue;
    std::filesystem::rename(file, folder / file.filename(), error);
    if (error)
      spdlog::error("session {}: cannot move {} to {}: {}", id, file.string(), folder.string(),
                    error.message());
  }
  spdlog::error("session {} cannot be read ({}); its files were moved to {} for inspection", id,
                reason, folder.string());
}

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

}  // namespace

std::shared_ptr<Session> SessionStore::loadFile(const std::string& id) {
  const std::filesystem::path path = fileOf(id);
  SessionRecord record = decodeSessionFile(readFile(path));
  if (!isSessionId(record.id) || record.id != id)
    throw std::runtime_error("the id does not match the file name");
  const bool damaged = !record.damage.empty();
  const bool storedWeights = record.weights.has_value();
  const std::string checksum = storedWeights ? record.weights->checksum : "";
  const bool storedImage = record.image.has_value();
  std::string imageChecksum;
  std::shared_ptr<Session> session =
      sessionFromRecord(std::move(record), weightsFileOf(id), imageFileOf(id), imageChecksum);
  std::lock_guard file(session->fileMutex_);
  session->imageChecksum_ = imageChecksum;
  const Session::State state = session->state();
  session->savedVersion_ = state.version;
  session->savedWeightsVersion_ = state.weightsVersion;
  session->savedWeightsChecksum_ = checksum;
  // Rewrite without what could not be used.
  if (damaged || (storedWeights && !state.skinning) || (storedImage && !session->image()))
    session->savedVersion_ = 0;
  recordStamp(*session);
  // Removed while it was read (deleted meanwhile): a copy with no file must
  // not pass for a session that was never written.
  if (session->fileStamp_ == Session::FileStamp{})
    throw std::runtime_error("its file was removed while it was read");
  return session;
}

void SessionStore::load() {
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
    if (!entry.is_regular_file() || path.extension() != ".json") continue;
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
      std::shared_ptr<Session> session = loadFile(id);
      sessions_.emplace(session->id(), std::move(session));
    } catch (const std::exception& e) {
      quarantine(id, e.what());
    }
  }
  removeOldTombstones(directory);
  spdlog::info("loaded {} stored session(s) from {}", sessions_.size(), directory.string());
}

void SessionStore::recordStamp(Session& session) {
  Session::FileStamp stamp;
  if (!statFile(fileOf(session.id()), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs))
    stamp = {};
  session.fileStamp_ = stamp;
}

std::shared_ptr<Session> SessionStore::reconcile(const std::string& id,
                                                 std::shared_ptr<Session> held) {
  if (!isSessionId(id)) return held;
  Session::FileStamp stamp;
  if (held) {
    // Held by a write of this process (the flusher's): that write checks the
    // file itself, and waiting for it would put the disk on the drag path.
    std::unique_lock file(held->fileMutex_, std::try_to_lock);
    if (!file.owns_lock()) return held;
    if (held->removed_) return nullptr;
    const bool exists =
        statFile(fileOf(id), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs);
    if (exists && stamp == held->fileStamp_) return held;
    if (!exists && held->fileStamp_ == Session::FileStamp{}) return held;  // never written
    // Rewritten or removed by another process: this copy is out of date, and
    // must never be written over the newer file.
    held->removed_ = true;
    if (!exists) {
      spdlog::info("session {}: its file was removed by another process", id);
      std::lock_guard lock(mutex_);
      if (const auto it = sessions_.find(id); it != sessions_.end() && it->second == held)
        sessions_.erase(it);
      return nullptr;
    }
    spdlog::info("session {}: reading it again, another process changed it", id);
  } else {
    {
      std::lock_guard lock(mutex_);
      if (deleted_.count(id)) return nullptr;
    }
    if (hasTombstone(id)) return nullptr;
    if (!statFile(fileOf(id), stamp.device, stamp.inode, stamp.size, stamp.mtimeNs)) return nullptr;
  }
  std::shared_ptr<Session> fresh;
  try {
    fresh = loadFile(id);
  } catch (const std::exception& e) {
    std::error_code ignored;
    const bool gone = !std::filesystem::exists(fileOf(id), ignored);
    if (gone)
      spdlog::info("session {}: its file was removed while it was read", id);
    else
      quarantine(id, e.what());
    if (held) {
      std::lock_guard lock(mutex_);
      if (const auto it = sessions_.find(id); it != sessions_.end() && it->second == held)
        sessions_.erase(it);
    }
    return nullptr;
  }
  {
    std::lock_guard lock(mutex_);
    if (deleted_.count(id)) return nullptr;  // deleted while it was read
    auto& slot = sessions_[id];
    if (slot && slot != held) return slot;  // another request read it first
    slot = fresh;
  }
  return fresh;
}

bool SessionStore::save(Session& session) {
  if (options_.dataDir.empty()) return true;
  std::lock_guard file(session.fileMutex_);
  if (session.removed_) return false;
  const Session::State state = session.state();
  if (session.savedVersion_ == state.version) return true;
  if (hasTombstone(session.id())) {
    std::lock_guard lock(mutex_);
    {
      // Deleted by another process: never written again.
      session.removed_ = true;
      if (const auto it = sessions_.find(session.id());
          it != sessions_.end() && it->second.get() == &session)
        sessions_.erase(it);
      return false;
    }
  }
  if (!(session.fileStamp_ == Session::FileStamp{})) {
    // Another process sharing the directory rewrote (or removed) the file
    // since this one last wrote or read it: its version is newer than this
    // copy, which is dropped rather than written over it. (A write racing
    // between this check and the rename below is not detected; it needs a
    // lock shared by the processes.)
    Session::FileStamp now;
    if (!statFile(fileOf(session.id()), now.device, now.inode, now.size, now.mtimeNs) ||
        !(now == session.fileStamp_)) {
      spdlog::warn("session {}: not saved, another process changed its file; reading that instead",
                   session.id());
      session.removed_ = true;
      std::lock_guard lock(mutex_);
      if (const auto it = sessions_.find(session.id());
          it != sessions_.end() && it->second.get() == &session)
        sessions_.erase(it);
      return false;
    }
  }
  // The weights file first: the session file that names it by checksum must
  // never be on disk before it.
  if (session.savedWeightsVersion_ != state.weightsVersion) {
    if (state.skinning) {
      const std::string bytes = encodeWeightsFile(state.skinning->weights);
      write(weightsFileOf(session.id()), bytes);
      session.savedWeightsChecksum_ = checksumOf(bytes);
    } else {
      session.savedWeightsChecksum_.clear();
    }
  }
  WeightsRecord weights;
  if (state.skinning) weights = {session.savedWeightsChecksum_, state.skinning->report};
  ImageRecord image;
  if (session.image())
    image = {session.imageChecksum_, session.image()->width, session.image()->height};
  write(
      fileOf(session.id()),
      encodeSessionFile(session.id(), session.name(), session.mesh(), state.pins, *state.pose,
                        state.poseFromDeform, state.handles, state.skinning ? &weights : nullptr,
                        session.image() ? &image : nullptr, &state.poses));
  if (session.savedWeightsVersion_ != state.weightsVersion && !state.skinning) {
    // No longer named by the session file.
    std::error_code ignored;
    std::filesystem::remove(weightsFileOf(session.id()), ignored);
  }
  session.savedWeightsVersion_ = state.weightsVersion;
  session.savedVersion_ = state.version;
  recordStamp(session);
  session.fileTouched_ = std::chrono::system_clock::now();
  return true;
}

void SessionStore::persist(Session& session) {
  if (save(session)) return;
  if (!holds(session.shared_from_this()))
    throw proto::ApiError(409, "superseded",
                          "another server changed or deleted the shape " + session.id() +
                              " at the same time; its version was kept: read it and retry");
}

namespace {

/// A failed write of a stored change as the client is to see it.
proto::ApiError storageFailure(const StorageError& e) {
  if (e.error == ENOSPC || e.error == EDQUOT)
    return proto::ApiError(507, "insufficient_storage",
                           "the server's disk is full: the change was not stored, and not made (" +
                               std::string(e.what()) + ")");
  return proto::ApiError(503, "storage_unavailable",
                         "the server cannot write to its disk: the change was not stored, and not "
                         "made (" + std::string(e.what()) + "); retry later");
}

}  // namespace

void SessionStore::commit(Session::Change& change) {
  Session& session = change.session();
  try {
    persist(session);
  } catch (const StorageError& e) {
    session.undo(change);
    spdlog::error("session {}: a change could not be stored and was undone: {}", session.id(),
                  e.what());
    throw storageFailure(e);
  }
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
    expireIdle();
    trimToBudget();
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
    if (!sessions_.count(id) && !deleted_.count(id)) return id;
  }
}

std::shared_ptr<Session> SessionStore::create(std::string name, Mesh2 mesh, MeshReport report,
                                              std::shared_ptr<const ImageRgba8> image,
                                              std::string_view encodedImage) {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = newId();
  }
  const bool withImage = image != nullptr;
  auto session = std::make_shared<Session>(std::move(id), std::move(name), std::move(mesh),
                                           std::move(report), std::move(image));
  // Written before the session is visible, so a failed write leaves nothing behind.
  try {
    if (withImage && !options_.dataDir.empty()) {
      session->imageChecksum_ = checksumOf(encodedImage);
      write(imageFileOf(session->id()), std::string(encodedImage));
    }
    try {
      save(*session);
    } catch (...) {
      std::error_code ignored;
      if (withImage && !options_.dataDir.empty())
        std::filesystem::remove(imageFileOf(session->id()), ignored);
      throw;
    }
  } catch (const StorageError& e) {
    spdlog::error("a new shape could not be stored: {}", e.what());
    throw storageFailure(e);
  }
  std::lock_guard lock(mutex_);
  sessions_.emplace(session->id(), session);
  return session;
}

std::shared_ptr<Session> SessionStore::find(const std::string& id) {
  std::shared_ptr<Session> session;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = sessions_.find(id); it != sessions_.end()) session = it->second;
  }
  if (!options_.dataDir.empty()) session = reconcile(id, std::move(session));
  if (session) {
    session->touch();
    if (options_.idleExpiry.count() > 0 && !options_.dataDir.empty()) touchFile(*session);
  }
  return session;
}

void SessionStore::touchFile(Session& session) {
  const auto now = std::chrono::system_clock::now();
  std::unique_lock file(session.fileMutex_, std::try_to_lock);
  if (!file.owns_lock()) return;  // being written, which refreshes the time anyway
  if (session.removed_ || now - session.fileTouched_ < options_.idleExpiry / 4) return;
  std::error_code error;
  std::filesystem::last_write_time(fileOf(session.id()), std::filesystem::file_time_type::clock::now(),
                                   error);
  if (error) return;
  session.fileTouched_ = now;
  recordStamp(session);
}

std::size_t SessionStore::trimToBudget() {
  if (options_.memoryBudgetBytes == 0) return 0;
  const auto resident = [this] {
    return options_.residentBytes ? options_.residentBytes()
                                 : static_cast<std::size_t>(residentBytes());
  };
  if (resident() <= options_.memoryBudgetBytes) return 0;
  std::vector<std::shared_ptr<Session>> sessions;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, session] : sessions_) sessions.push_back(session);
  }
  std::sort(sessions.begin(), sessions.end(),
            [](const auto& a, const auto& b) { return a->lastUsed() < b->lastUsed(); });
  std::size_t dropped = 0;
  // The most recently used session keeps its precomputations: it is being
  // dragged, and dropping them would rebuild them on every request.
  for (std::size_t i = 0; i + 1 < sessions.size(); ++i) {
    if (!sessions[i]->dropPrecomputed()) continue;
    ++dropped;
    ++evictions_;
    // Freed blocks go back to the system only when the heap is trimmed.
    ::malloc_trim(0);
    if (resident() <= options_.memoryBudgetBytes) break;
  }
  if (dropped)
    spdlog::info("memory budget: dropped the precomputations of {} session(s), {} MiB resident",
                 dropped, resident() >> 20);
  return dropped;
}

std::size_t SessionStore::expireIdle() {
  if (options_.idleExpiry.count() == 0) return 0;
  const auto steadyNow = std::chrono::steady_clock::now();
  const auto fileNow = std::filesystem::file_time_type::clock::now();
  std::vector<std::string> idle;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, session] : sessions_)
      if (!session->kept() && steadyNow - session->lastUsed() > options_.idleExpiry)
        idle.push_back(id);
  }
  std::size_t expired = 0;
  for (const std::string& id : idle) {
    if (!options_.dataDir.empty()) {
      // Used elsewhere (another process refreshes the file's time)?
      std::error_code error;
      const auto written = std::filesystem::last_write_time(fileOf(id), error);
      if (!error && fileNow - written <= options_.idleExpiry) continue;
    }
    if (remove(id)) {
      ++expired;
      ++expirations_;
      spdlog::info("session {}: expired after {} s unused", id, options_.idleExpiry.count());
    }
  }
  return expired;
}

bool SessionStore::holds(const std::shared_ptr<Session>& session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session->id());
  return it != sessions_.end() && it->second == session;
}

std::shared_ptr<Session> SessionStore::get(const std::string& id) {
  auto session = find(id);
  if (!session) throw proto::notFound("no shape with id \"" + id + "\"");
  return session;
}

bool SessionStore::remove(const std::string& id) {
  // Stored by another process and not read here yet: read it, to delete it.
  if (!options_.dataDir.empty()) find(id);
  std::shared_ptr<Session> session;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return false;
    session = std::move(it->second);
    sessions_.erase(it);
    // From here on no lookup reads it back and no write in flight stores it.
    deleted_.insert(id);
  }
  std::lock_guard file(session->fileMutex_);
  session->removed_ = true;
  if (!options_.dataDir.empty()) {
    // The tombstone first: a process that reads the directory after this
    // (another replica, or this one restarted) never serves the session again.
    try {
      write(tombstoneOf(id), "");
    } catch (const std::exception& e) {
      spdlog::warn("session {}: cannot write its tombstone: {}", id, e.what());
    }
    std::error_code error;
    std::filesystem::remove(fileOf(id), error);
    if (error) spdlog::warn("cannot remove the file of session {}: {}", id, error.message());
    std::filesystem::remove(weightsFileOf(id), error);
    if (error) spdlog::warn("cannot remove the weights of session {}: {}", id, error.message());
    std::filesystem::remove(imageFileOf(id), error);
    if (error) spdlog::warn("cannot remove the image of session {}: {}", id, error.message());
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

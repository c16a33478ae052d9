#include "server/session.h"

#include <cmath>
#include <stdexcept>

#include "core/base/errors.h"

namespace deform::server {
namespace {

SessionConflict pinsNotSet(const std::string& id) {
  return SessionConflict(SessionConflict::Kind::PinsNotSet,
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

double elapsedMs(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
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
  std::map<std::string, std::shared_ptr<const PinDeformer>> methods;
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

std::shared_ptr<const ArapDeformer> Session::setPins(std::vector<MeshPin> pins) {
  std::shared_ptr<const ArapDeformer> deformer;
  if (!pins.empty()) deformer = std::make_shared<const ArapDeformer>(mesh_, report_, pins);
  std::lock_guard lock(mutex_);
  pins_ = std::move(pins);
  deformer_ = deformer;
  methods_.clear();
  ++pinGeneration_;
  ++version_;
  return deformer;
}

std::shared_ptr<const ArapDeformer> Session::rebuildDeformer(std::uint64_t generation,
                                                             const std::vector<MeshPin>& pins) {
  std::lock_guard rebuild(rebuildMutex_);
  {
    std::lock_guard lock(mutex_);
    if (pinGeneration_ == generation && deformer_) return deformer_;  // built while we waited
  }
  auto deformer = std::make_shared<const ArapDeformer>(mesh_, report_, pins);
  std::lock_guard lock(mutex_);
  if (pinGeneration_ == generation) deformer_ = deformer;
  return deformer;
}

ArapResult Session::deform(const Eigen::MatrixX2d& targets, const ArapSolveOptions& options) {
  std::shared_ptr<const ArapDeformer> deformer;
  std::shared_ptr<const Eigen::MatrixX2d> warmStart;
  std::shared_ptr<const ArapWarmState> warmState;
  std::vector<MeshPin> pins;
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    if (pins_.empty()) throw pinsNotSet(id_);
    deformer = deformer_;
    if (poseFromDeform_) {
      warmStart = pose_;
      warmState = warmState_;
    }
    if (!deformer) {
      pins = pins_;
      generation = pinGeneration_;
    }
  }
  if (!deformer) deformer = rebuildDeformer(generation, pins);

  // A current pose far from the shape (an LBS blend with huge transforms
  // leaves one) is no warm start: the core then solves afresh, so no earlier
  // answer can make later drags fail.
  ArapResult result = deformer->solve(targets, options, warmStart.get(), warmState.get());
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
  warmState_ = std::move(result.warmState);
  poseFromDeform_ = true;
  ++version_;
  return result;
}

Session::MethodResult Session::deformWith(const DeformMethod& method,
                                          const MethodParameters& parameters,
                                          const Eigen::MatrixX2d& targets,
                                          const std::vector<double>& angles) {
  const std::string key = precomputationKey(method, parameters);
  std::shared_ptr<const PinDeformer> deformer;
  std::vector<MeshPin> pins;
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    if (pins_.empty()) throw pinsNotSet(id_);
    if (const auto it = methods_.find(key); it != methods_.end()) deformer = it->second;
    pins = pins_;
    generation = pinGeneration_;
  }
  MethodResult result;
  if (!deformer) {
    if (!method.make)
      throw std::invalid_argument(std::string(method.name) + " has no pin deformer");
    const auto start = std::chrono::steady_clock::now();
    deformer = method.make(mesh_, pins, parameters);
    result.precomputeMs = elapsedMs(start);
    std::lock_guard lock(mutex_);
    if (pinGeneration_ == generation) methods_.emplace(key, deformer);
  }
  const auto start = std::chrono::steady_clock::now();
  result.vertices = angles.empty() ? deformer->solve(targets) : deformer->solveTurning(targets, angles);
  requireFinite(result.vertices, "targets");
  result.solveMs = elapsedMs(start);
  auto pose = std::make_shared<const Eigen::MatrixX2d>(result.vertices);
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  warmState_.reset();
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
    throw SessionConflict(
        SessionConflict::Kind::TooManyPoses,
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
    throw SessionConflict(SessionConflict::Kind::HandlesNotSet,
                          "set handles (PUT /v1/shapes/" + id_ + "/handles) first");
  if (!skinning_)
    throw SessionConflict(
        SessionConflict::Kind::WeightsPending,
        weightsJob_.empty()
            ? "the weights of the handles are being computed"
            : "the weights of the handles are being computed (GET /v1/jobs/" + weightsJob_ + ")");
  return skinning_;
}

void Session::setPose(std::shared_ptr<const Eigen::MatrixX2d> pose) {
  requireFinite(*pose, "transforms");
  std::lock_guard lock(mutex_);
  pose_ = std::move(pose);
  warmState_.reset();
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

void Session::restore(std::vector<MeshPin> pins, Eigen::MatrixX2d pose, bool poseFromDeform,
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
  warmState_.reset();
  poseFromDeform_ = poseFromDeform;
  handles_ = std::move(handles);
  skinning_ = std::move(skinning);
  weightsJob_.clear();
  ++pinGeneration_;
  ++handlesGeneration_;
  ++weightsVersion_;
  ++version_;
}

}  // namespace deform::server

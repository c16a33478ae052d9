#pragma once
/// A shape session: the mesh being manipulated and everything set on it.

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "core/methods/arap.h"
#include "core/methods/arap_interpolation.h"
#include "core/skinning/handles.h"
#include "server/methods.h"
#include "server/session_errors.h"
#include "server/skinning.h"

namespace deform::server {

/// One shape being manipulated: an immutable validated mesh, plus pins and
/// their deformer, skinning handles and their weights, and the current pose
/// behind a per-session mutex.
///
/// Thread safety: every member function may be called concurrently. The lock
/// is never held during a factorization, a solve or a weight computation, so
/// slow work does not block reading the session, and a pin or weight update
/// is seen whole or not at all.
class Session : public std::enable_shared_from_this<Session> {
 public:
  /// @param mesh    validated rest mesh, #V vertices
  /// @param report  its validation report
  /// @param image   the picture the shape was cut from (its rest positions
  ///                are pixels of it), or null
  Session(std::string id, std::string name, Mesh2 mesh, MeshReport report,
          std::shared_ptr<const ImageRgba8> image = nullptr);

  const std::string& id() const { return id_; }
  const std::string& name() const { return name_; }
  const Mesh2& mesh() const { return mesh_; }
  const MeshReport& report() const { return report_; }
  /// The uploaded picture, or null for a shape made from a mesh.
  const std::shared_ptr<const ImageRgba8>& image() const { return image_; }

  /// A consistent snapshot of the mutable parts.
  struct State {
    /// #P pinned vertex indices, in the order the client gave them.
    std::vector<MeshPin> pins;
    /// Precomputation for `pins`; null when there are no pins, or when the
    /// pins were restored from disk and no deform has run yet.
    std::shared_ptr<const ArapDeformer> deformer;
    /// #V×2 current pose (the rest positions until the first deform).
    std::shared_ptr<const Eigen::MatrixX2d> pose;
    /// Whether `pose` came from a deform (and is then the next warm start).
    bool poseFromDeform = false;
    /// #H skinning handles in the order given; empty when none are set.
    std::vector<Handle> handles;
    /// The weights of `handles`; null when there are none or while they are
    /// being computed.
    std::shared_ptr<const Skinning> skinning;
    /// The background job computing them ("" when none is).
    std::string weightsJob;
    /// Incremented by every change of the handle set.
    std::uint64_t handlesGeneration = 0;
    /// Incremented whenever `skinning` changes.
    std::uint64_t weightsVersion = 0;
    /// Stored poses by name, #V×2 each.
    std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses;
    /// Incremented by every change.
    std::uint64_t version = 0;
  };
  /// O(#P + handle vertices) copy under the lock.
  State state() const;

  /// Replaces the pin set. The new deformer (the factorization, the expensive
  /// part) is built before the lock is taken; pins and deformer are then
  /// swapped together. The pose is kept.
  /// @param pins  distinct pins (resolved by resolvePins); empty clears
  /// @return the new deformer, null for an empty pin set
  /// @throws InvalidInput ("i": a bad pin) or NumericalFailure from the deformer
  std::shared_ptr<const ArapDeformer> setPins(std::vector<MeshPin> pins);

  /// Deforms from the current pose: the pins' deformer and the pose are
  /// snapshotted under the lock, solved outside it, and the result stored as
  /// the new pose. The pose is the warm start only if it came from a deform.
  /// @param targets  #P×2 target positions, in pin order
  /// @throws SessionConflict PinsNotSet when there are no pins;
  ///         InvalidInput ("targets": wrong count, "targets/i": not finite)
  ArapResult deform(const Eigen::MatrixX2d& targets, const ArapSolveOptions& options);

  /// What deformWith did.
  struct MethodResult {
    /// #V×2, the new pose.
    Eigen::MatrixX2d vertices;
    /// Time spent building the method's precomputation in this call (0 when
    /// it was there already), and the solve, ms.
    double precomputeMs = 0, solveMs = 0;
  };

  /// Deforms with a method driven by a PinDeformer (MethodDriver::Pins). Its
  /// precomputation for the current pins is built on first use by
  /// `method.make`, outside the lock, and kept under precomputationKey until
  /// the pins change. The result becomes the pose, but not the warm start of
  /// the next ARAP deform (a baseline's pose may be folded).
  /// @param targets  #P×2, in pin order
  /// @param angles   none, or #P pin angles (radians, NaN: the pin does not
  ///                 turn); a method that cannot turn pins refuses any
  /// @throws SessionConflict PinsNotSet; InvalidInput from the method
  MethodResult deformWith(const DeformMethod& method, const MethodParameters& parameters,
                          const Eigen::MatrixX2d& targets, const std::vector<double>& angles = {});

  /// The ARAP interpolator between `from` and `to` (#V×2 each) with the
  /// given options: the one built by an earlier call for the same poses and
  /// options (compared exactly), or a new one from `make`, built outside the
  /// lock; the last kInterpolatorCache ones are kept, so scrubbing between two
  /// poses factors once.
  /// @param built  set to whether `make` ran
  std::shared_ptr<const ArapInterpolator> interpolator(
      const Eigen::MatrixX2d& from, const Eigen::MatrixX2d& to,
      const ArapInterpolationOptions& options,
      const std::function<std::shared_ptr<const ArapInterpolator>()>& make, bool& built);
  static constexpr std::size_t kInterpolatorCache = 4;

  /// Largest number of stored poses per session.
  static constexpr std::size_t kMaxPoses = 64;
  /// Stores `pose` (#V×2) under `name`, replacing one of that name.
  /// @return whether a pose of that name existed
  /// @throws SessionConflict TooManyPoses past kMaxPoses
  bool storePose(const std::string& name, std::shared_ptr<const Eigen::MatrixX2d> pose);
  /// The stored pose, or null.
  std::shared_ptr<const Eigen::MatrixX2d> pose(const std::string& name) const;
  /// Names of the stored poses, sorted.
  std::vector<std::string> poseNames() const;
  /// Removes a stored pose; false when there was none.
  bool removePose(const std::string& name);

  /// What setHandles did.
  struct HandlesChange {
    /// The weights, when the handle set is the current one and they are
    /// known: nothing changed and nothing is to compute.
    std::shared_ptr<const Skinning> skinning;
    /// The job already computing them, when the handle set is the current
    /// one and its weights are on their way: nothing changed.
    std::string job;
    /// Generation of the (new or current) handle set, for finishWeights.
    std::uint64_t generation = 0;
  };

  /// Replaces the handle set, unless it is the current one (sameHandles).
  /// The new set has no weights until finishWeights; deforms meanwhile get
  /// 409 weights_pending. An empty set clears the handles.
  /// @param handles  resolved on this session's mesh
  HandlesChange setHandles(std::vector<Handle> handles);

  /// Whether `generation` is still the current handle set.
  bool handlesCurrent(std::uint64_t generation) const;

  /// Records the job computing the weights of `generation`, if that is still
  /// the current handle set and its weights are not in yet.
  void setWeightsJob(std::uint64_t generation, std::string job);

  /// Installs the weights of handle set `generation`, all at once.
  /// @return whether the session now has weights for these handles: false
  ///         (and nothing changes) when a different handle set replaced them
  bool finishWeights(std::uint64_t generation, std::shared_ptr<const Skinning> skinning);

  /// Gives up on handle set `generation` (its weights could not be
  /// computed): the handles are cleared if it is still the current set.
  void failWeights(std::uint64_t generation);

  /// The weights to deform with or to show.
  /// @throws SessionConflict HandlesNotSet when there are no handles,
  ///         WeightsPending while their weights are being computed
  std::shared_ptr<const Skinning> skinning() const;

  /// Makes `pose` (#V×2, computed from the weights) the current pose and the
  /// warm start of the next ARAP deform.
  void setPose(std::shared_ptr<const Eigen::MatrixX2d> pose);

  /// Drops what can be rebuilt from the session's own data: the pins'
  /// factorization, the other pin methods' precomputations and the cached
  /// interpolators. The next request that needs one builds it again.
  /// @return whether anything was dropped
  bool dropPrecomputed();
  /// Whether any such precomputation is held.
  bool hasPrecomputed() const;

  /// Marks the session used now (SessionStore::find does).
  void touch();
  /// When the session was last used.
  std::chrono::steady_clock::time_point lastUsed() const;
  /// Exempts the session from idle expiry (the sample shape).
  void setKeep(bool keep) { keep_ = keep; }
  bool kept() const { return keep_; }

  /// A stored change in progress (pins, handles, stored poses): it
  /// serializes the stored changes of one session and remembers what they
  /// replace, so that a change that could not be written is undone
  /// (SessionStore::commit) instead of staying visible in memory. Taken
  /// before the change is applied; the pose is not part of it (deforms go on
  /// meanwhile).
  class Change {
   public:
    Session& session() const { return *session_; }

   private:
    friend class Session;
    explicit Change(Session& session);
    Session* session_;
    std::unique_lock<std::mutex> serial_;
    std::vector<MeshPin> pins_;
    std::shared_ptr<const ArapDeformer> deformer_;
    std::map<std::string, std::shared_ptr<const PinDeformer>> methods_;
    std::vector<Handle> handles_;
    std::shared_ptr<const Skinning> skinning_;
    std::string weightsJob_;
    std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses_;
  };
  /// Starts a stored change; blocks while another one of this session is in
  /// progress.
  Change beginChange();

  /// Restores the state read from disk; the deformer is rebuilt by the first
  /// deform.
  /// @param pose       #V×2
  /// @param handles    validated against the mesh
  /// @param skinning   their weights, or null when they must be recomputed
  void restore(std::vector<MeshPin> pins, Eigen::MatrixX2d pose, bool poseFromDeform,
               std::vector<Handle> handles = {},
               std::shared_ptr<const Skinning> skinning = nullptr,
               std::map<std::string, Eigen::MatrixX2d> poses = {});

  /// Undoes the change: pins, handles, weights and stored poses return to
  /// what they were when it began (the store does, when the change could not
  /// be stored).
  void undo(const Change& change);

 private:
  /// The deformer for the pins of `generation`, building it if no one has.
  std::shared_ptr<const ArapDeformer> rebuildDeformer(std::uint64_t generation,
                                                      const std::vector<MeshPin>& pins);

  const std::string id_;
  const std::string name_;
  const Mesh2 mesh_;
  const MeshReport report_;
  const std::shared_ptr<const ImageRgba8> image_;

  mutable std::mutex mutex_;  // guards the members below
  std::vector<MeshPin> pins_;
  std::shared_ptr<const ArapDeformer> deformer_;
  std::shared_ptr<const Eigen::MatrixX2d> pose_;
  // What the ARAP answer that is pose_ leaves for the next solve (null when
  // pose_ came from elsewhere).
  std::shared_ptr<const ArapWarmState> warmState_;
  bool poseFromDeform_ = false;
  std::vector<Handle> handles_;
  std::shared_ptr<const Skinning> skinning_;
  std::string weightsJob_;
  std::uint64_t handlesGeneration_ = 0;
  std::uint64_t weightsVersion_ = 0;
  /// Precomputations of the PinDeformer methods for pins_, by precomputationKey.
  std::map<std::string, std::shared_ptr<const PinDeformer>> methods_;
  std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses_;
  /// Most recently used first.
  std::list<std::shared_ptr<const ArapInterpolator>> interpolators_;
  std::uint64_t version_ = 1;
  /// Incremented by every pin change; tells a lazy rebuild whether its pins
  /// are still current.
  std::uint64_t pinGeneration_ = 0;

  /// Serializes lazy rebuilds, so concurrent first deforms factor once.
  std::mutex rebuildMutex_;
  /// Serializes stored changes (Change).
  std::mutex changeMutex_;

  /// steady_clock time of the last use, in nanoseconds since its epoch.
  std::atomic<std::int64_t> lastUsedNs_{0};
  /// Never expired for idleness (the sample shape).
  std::atomic<bool> keep_{false};
};

}  // namespace deform::server

#pragma once
/// Shape sessions and the table and on-disk store that hold them.

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <cstdint>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "core/methods/arap.h"
#include "core/methods/arap_interpolation.h"
#include "core/skinning/handles.h"
#include "server/pin_methods.h"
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
    std::vector<int> pins;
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
  /// @param pins  distinct vertex indices (resolved by resolvePins); empty clears
  /// @return the new deformer, null for an empty pin set
  /// @throws InvalidInput ("i": a bad pin) or NumericalFailure from the deformer
  std::shared_ptr<const ArapDeformer> setPins(std::vector<int> pins);

  /// Deforms from the current pose: the pins' deformer and the pose are
  /// snapshotted under the lock, solved outside it, and the result stored as
  /// the new pose. The pose is the warm start only if it came from a deform.
  /// @param targets  #P×2 target positions, in pin order
  /// @throws proto::ApiError 409 pins_not_set when there are no pins;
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

  /// Deforms with a pin method other than ARAP (server/pin_methods.h). Its
  /// precomputation for the current pins is built on first use, outside the
  /// lock, and kept under `key` until the pins change. The result becomes the
  /// pose, but not the warm start of the next ARAP deform (a baseline's pose
  /// may be folded).
  /// @throws proto::ApiError 409 pins_not_set; InvalidInput from the method
  MethodResult deformWith(const std::string& key,
                          const std::function<std::shared_ptr<const PinMethod>(
                              const Mesh2&, const std::vector<int>&)>& make,
                          const Eigen::MatrixX2d& targets);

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
  /// @throws proto::ApiError 409 too_many_poses past kMaxPoses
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
  /// @throws proto::ApiError 409 handles_not_set when there are no handles,
  ///         409 weights_pending while their weights are being computed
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
    friend class SessionStore;
    explicit Change(Session& session);
    Session* session_;
    std::unique_lock<std::mutex> serial_;
    std::vector<int> pins_;
    std::shared_ptr<const ArapDeformer> deformer_;
    std::map<std::string, std::shared_ptr<const PinMethod>> methods_;
    std::vector<Handle> handles_;
    std::shared_ptr<const Skinning> skinning_;
    std::string weightsJob_;
    std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses_;
  };
  /// Starts a stored change; blocks while another one of this session is in
  /// progress.
  Change beginChange();

  /// Restores the state read from disk; the deformer is rebuilt by the first
  /// deform (see SessionStore).
  /// @param pose       #V×2
  /// @param handles    validated against the mesh
  /// @param skinning   their weights, or null when they must be recomputed
  void restore(std::vector<int> pins, Eigen::MatrixX2d pose, bool poseFromDeform,
               std::vector<Handle> handles = {},
               std::shared_ptr<const Skinning> skinning = nullptr,
               std::map<std::string, Eigen::MatrixX2d> poses = {});

 private:
  friend class SessionStore;

  /// Undoes the change: pins, handles, weights and stored poses return to
  /// what they were when it began.
  void undo(const Change& change);

  /// The deformer for the pins of `generation`, building it if no one has.
  std::shared_ptr<const ArapDeformer> rebuildDeformer(std::uint64_t generation,
                                                      const std::vector<int>& pins);

  const std::string id_;
  const std::string name_;
  const Mesh2 mesh_;
  const MeshReport report_;
  const std::shared_ptr<const ImageRgba8> image_;

  mutable std::mutex mutex_;  // guards the members below
  std::vector<int> pins_;
  std::shared_ptr<const ArapDeformer> deformer_;
  std::shared_ptr<const Eigen::MatrixX2d> pose_;
  bool poseFromDeform_ = false;
  std::vector<Handle> handles_;
  std::shared_ptr<const Skinning> skinning_;
  std::string weightsJob_;
  std::uint64_t handlesGeneration_ = 0;
  std::uint64_t weightsVersion_ = 0;
  /// Precomputations of the other pin methods for pins_, by pinMethodKey.
  std::map<std::string, std::shared_ptr<const PinMethod>> methods_;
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

  /// Serializes writes of this session's file; guards `removed_`.
  std::mutex fileMutex_;
  bool removed_ = false;
  /// Version last written to disk.
  std::atomic<std::uint64_t> savedVersion_{0};
  /// weightsVersion last written to disk, and the checksum of that weights
  /// file (guarded by fileMutex_).
  std::uint64_t savedWeightsVersion_ = 0;
  std::string savedWeightsChecksum_;
  /// Identity of the session file as this process last wrote or read it
  /// (guarded by fileMutex_): a different one means another process rewrote
  /// it. All zero before the first write.
  struct FileStamp {
    std::uint64_t device = 0, inode = 0, size = 0;
    std::int64_t mtimeNs = 0;
    bool operator==(const FileStamp& o) const {
      return device == o.device && inode == o.inode && size == o.size && mtimeNs == o.mtimeNs;
    }
  };
  FileStamp fileStamp_;
  /// Wall-clock time at which this process last refreshed the file's
  /// modification time as a sign of use (guarded by fileMutex_).
  std::chrono::system_clock::time_point fileTouched_{};
  /// steady_clock time of the last use, in nanoseconds since its epoch.
  std::atomic<std::int64_t> lastUsedNs_{0};
  /// Never expired for idleness (the sample shape).
  std::atomic<bool> keep_{false};
  /// Checksum of the stored image file ("" when none); set before the
  /// session is visible, never changed.
  std::string imageChecksum_;
};

struct SessionStoreOptions {
  /// Root of the store; sessions live in <dataDir>/shapes/<id>.json, their
  /// skinning weights in <dataDir>/shapes/<id>.weights and the picture of a
  /// cut-out in <dataDir>/shapes/<id>.image. Empty: keep
  /// sessions in memory only.
  std::filesystem::path dataDir;
  /// How often changed sessions are written back (and the budget and the
  /// idle expiry are checked).
  std::chrono::milliseconds flushInterval{1000};
  /// Resident memory above which trimToBudget drops the precomputations of
  /// the least recently used sessions; 0: no budget.
  std::size_t memoryBudgetBytes = 0;
  /// The process's resident memory in bytes; /proc/self/statm when empty.
  std::function<std::size_t()> residentBytes{};
  /// Writes a file atomically; writeFileAtomically when empty. A seam for
  /// tests of a full or failing disk.
  std::function<void(const std::filesystem::path&, const std::string&)> writeFile{};
  /// Sessions unused for this long are deleted, files and all; 0: never.
  /// Use is judged by this process's own requests and by the session file's
  /// modification time, which every process serving the session refreshes
  /// (at most every quarter of the expiry), so replicas sharing the data
  /// directory do not expire each other's live sessions.
  std::chrono::seconds idleExpiry{0};
};

/// The table of sessions, and their on-disk copies.
///
/// Creating a session writes its file before returning, and so does persist()
/// (which the server calls for pin and handle sets and stored poses). Deforms
/// only mark the session changed: a background thread writes changed
/// sessions about once per `flushInterval`, and the destructor writes the
/// rest, so no request waits for the disk on the drag path. Files are written
/// atomically (temporary file + rename).
///
/// Weights are written to their own binary file when they change (before the
/// session file that names them by checksum), not with every pose.
///
/// On construction every stored session is loaded. A pose that cannot be
/// read is replaced by the rest pose (with a warning), so that the shape, its
/// pins, handles and stored poses stay reachable; a file that does not parse
/// or validate at all is moved to <dataDir>/quarantine/ with an error in the
/// log, and the rest are served.
///
/// A deleted session stays deleted: its id is remembered, and a tombstone
/// file <id>.deleted tells other processes sharing the directory (and this
/// one after a restart) never to read or write it again, whatever request
/// was in flight when it was deleted. Several processes may share one data
/// directory: find() reads a session it does not hold from its file, and
/// reads a held one again when its file was rewritten by another process
/// (one stat per lookup), or forgets it when the file was removed. Deformers of restored pins are
/// rebuilt lazily by the first deform, which keeps start-up time independent
/// of how many factorizations the store holds. Weights are read back as
/// stored; a session whose weights file is missing or does not match keeps
/// its handles without weights (State::skinning null) for the caller to
/// recompute.
class SessionStore {
 public:
  /// @throws std::filesystem::filesystem_error when the data directory cannot be created
  explicit SessionStore(SessionStoreOptions options);
  /// Stops the flusher and writes every changed session.
  ~SessionStore();
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  /// Adds a session with a new id (128 random bits as 32 hex digits) and
  /// writes its files (the image first) before it is visible; a failed
  /// write leaves nothing behind.
  /// @param mesh          validated mesh with its report
  /// @param image         the picture of a cut-out, or null
  /// @param encodedImage  that picture's bytes as uploaded (stored as they are)
  /// @throws std::runtime_error when a file cannot be written
  std::shared_ptr<Session> create(std::string name, Mesh2 mesh, MeshReport report,
                                  std::shared_ptr<const ImageRgba8> image = nullptr,
                                  std::string_view encodedImage = {});

  /// The session, or null; marks it used. With a data directory, the
  /// session's file decides: a session is read from it when it is not held
  /// or when another process rewrote it, and forgotten when it is gone.
  std::shared_ptr<Session> find(const std::string& id);
  /// The session.
  /// @throws proto::ApiError 404 not_found
  std::shared_ptr<Session> get(const std::string& id);
  /// Whether `session` is the one held under its id (it was neither removed
  /// nor replaced by a newer copy from disk); does not touch the disk.
  bool holds(const std::shared_ptr<Session>& session) const;
  /// Removes the session and its file; false when there was none.
  bool remove(const std::string& id);
  /// All sessions held, ordered by name then id.
  std::vector<std::shared_ptr<Session>> list() const;
  std::size_t size() const;

  /// When resident memory is over the budget: drops the precomputations of
  /// the least recently used sessions, one session at a time, until it is
  /// under or only the most recently used session holds any.
  /// @return how many sessions' precomputations were dropped
  std::size_t trimToBudget();
  /// Deletes the sessions idle for longer than the expiry (none without one).
  /// @return how many were deleted
  std::size_t expireIdle();
  /// Precomputations dropped by trimToBudget, and sessions expired, so far.
  std::uint64_t evictions() const { return evictions_; }
  std::uint64_t expirations() const { return expirations_; }

  /// Writes every changed session now.
  void flush();

  /// Writes the session of a stored change now (persist), and undoes the
  /// change when it cannot be written, so that what could not be stored is
  /// never visible.
  /// @throws proto::ApiError 507 insufficient_storage (the disk is full) or
  ///         503 storage_unavailable (another I/O error), the change undone;
  ///         409 superseded as persist does
  void commit(Session::Change& change);

  /// Writes this session now if it changed (atomically: temporary file,
  /// fsync, rename), for changes that must be on disk before they are
  /// answered: pin and handle sets, weights, stored poses. Deforms are left
  /// to the flusher, off the drag path.
  /// @throws std::runtime_error when the file cannot be written;
  ///         proto::ApiError 409 superseded when another process changed the
  ///         file since this one read it (this copy is then dropped)
  void persist(Session& session);

 private:
  void load();
  /// Moves an unreadable session's files to <dataDir>/quarantine/, so that
  /// they are kept for inspection and not read again.
  void quarantine(const std::string& id, const std::string& reason);
  /// Whether another process sharing the directory (or this one before a
  /// restart) deleted the session: its tombstone file <id>.deleted. One stat.
  bool hasTombstone(const std::string& id) const;
  /// Removes the tombstones older than a day (and any file a write that
  /// raced a deletion left beside one), at start-up.
  void removeOldTombstones(const std::filesystem::path& directory);
  std::filesystem::path tombstoneOf(const std::string& id) const;
  void write(const std::filesystem::path& path, const std::string& content) const;
  /// Reads the session file of `id` into a new session.
  /// @throws std::exception when it cannot be read or does not validate
  std::shared_ptr<Session> loadFile(const std::string& id);
  /// find() against the data directory: `held` (possibly null) checked
  /// against the file of `id`.
  std::shared_ptr<Session> reconcile(const std::string& id, std::shared_ptr<Session> held);
  /// Writes the session if it changed.
  /// @return false when it was not written because it is no longer the
  ///         store's (removed, or rewritten by another process)
  bool save(Session& session);
  /// Records the session file's identity after this process wrote or read it
  /// (with the session's fileMutex_ held).
  void recordStamp(Session& session);
  /// Refreshes the session file's modification time when it is used and the
  /// last refresh is older than a quarter of the idle expiry.
  void touchFile(Session& session);
  std::filesystem::path fileOf(const std::string& id) const;
  std::filesystem::path weightsFileOf(const std::string& id) const;
  std::filesystem::path imageFileOf(const std::string& id) const;
  std::string newId();
  void flusherLoop();

  SessionStoreOptions options_;

  mutable std::mutex mutex_;  // guards sessions_ and random_
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  /// Ids deleted while this process ran: never read back from disk, nor
  /// written again by a request that held the session when it was deleted.
  std::set<std::string> deleted_;
  std::random_device random_;
  std::atomic<std::uint64_t> evictions_{0}, expirations_{0};

  std::mutex flusherMutex_;
  std::condition_variable flusherWake_;
  bool stopping_ = false;
  std::thread flusher_;
};

}  // namespace deform::server

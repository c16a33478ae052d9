#pragma once
/// The sessions this process holds, in front of the medium that keeps them
/// (server/store/medium.h): a directory, a PostgreSQL database, or nothing
/// (memory only).

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "server/session.h"
#include "server/session_errors.h"
#include "server/session_file.h"
#include "server/store/medium.h"

namespace deform::server {

struct SessionStoreOptions {
  /// Where sessions are kept when `url` is empty: <dataDir>/shapes/<id>/
  /// (FileMedium). Empty too: in memory only.
  std::filesystem::path dataDir;
  /// A PostgreSQL connection URI (postgres://... or postgresql://...):
  /// sessions are kept in that database (PgMedium) instead.
  std::string url;
  /// How often changed sessions are written back (and the budget and the
  /// idle expiry are checked).
  std::chrono::milliseconds flushInterval{1000};
  /// Resident memory above which trimToBudget drops the precomputations of
  /// the least recently used sessions; 0: no budget.
  std::size_t memoryBudgetBytes = 0;
  /// The process's resident memory in bytes; /proc/self/statm when empty.
  std::function<std::size_t()> residentBytes{};
  /// Writes a file atomically; writeFileAtomically when empty. A seam for
  /// tests of a full or failing disk (directory store only).
  std::function<void(const std::filesystem::path&, const std::string&)> writeFile{};
  /// Sessions unused for this long are deleted; 0: never. Every process
  /// serving a session marks it used in the medium (at most every quarter
  /// of the expiry), so replicas do not expire each other's live sessions.
  std::chrono::seconds idleExpiry{0};
};

/// The medium the options ask for: PgMedium for a URL, FileMedium for a
/// data directory, null (memory only) for neither.
/// @throws std::invalid_argument for a URL of another scheme; StorageError
///         when the database cannot be reached;
///         std::filesystem::filesystem_error when the directory cannot be made
std::unique_ptr<Medium> openMedium(const SessionStoreOptions& options);

/// The sessions held by this process and their stored copies.
///
/// A session is read from the medium when it is first asked for (nothing is
/// read at start-up), and read again when another replica changed it
/// (Medium::changedSince, on every lookup): the stale copy, with its cached
/// factorizations, is dropped. Every stored change writes only the parts
/// that changed since the copy was read or last written, as a compare and
/// swap on the session's version: a copy that another replica superseded is
/// never written over the newer one.
///
/// Every member function may be called concurrently.
class Store {
 public:
  /// @param medium  where sessions are kept; null: in memory only
  explicit Store(std::unique_ptr<Medium> medium,
                 std::chrono::seconds idleExpiry = std::chrono::seconds{0});

  /// Adds a session with a new id (128 random bits as 32 hex digits) and
  /// stores it before it is visible; a failed write leaves nothing behind.
  /// @param image         the picture of a cut-out, or null
  /// @param encodedImage  that picture's bytes as uploaded (stored as they are)
  /// @param keep          exempt from idle expiry (the sample shape)
  /// @throws StorageFailure when it cannot be stored
  std::shared_ptr<Session> create(std::string name, Mesh2 mesh, MeshReport report,
                                  std::shared_ptr<const ImageRgba8> image = nullptr,
                                  std::string_view encodedImage = {}, bool keep = false);

  /// The session, or null; marks it used.
  /// @throws StorageFailure when the medium cannot be reached
  std::shared_ptr<Session> find(const std::string& id);

  /// Whether `session` is the one held under its id (it was neither removed
  /// nor replaced by a newer stored copy); does not consult the medium.
  bool holds(const std::shared_ptr<Session>& session) const;

  /// Removes the session and its stored copy, for good: no replica serves
  /// or writes it again.
  /// @return false when there was none
  /// @throws StorageFailure when the medium cannot be reached
  bool remove(const std::string& id);

  /// The sessions held by this process, in id order.
  std::vector<std::shared_ptr<Session>> list() const;
  std::size_t size() const;

  /// A page of every stored session (or of those held, in memory only), in
  /// id order.
  /// @throws StorageFailure when the medium cannot be reached
  SummaryPage page(std::size_t limit, const std::string& after);

  /// Stores what changed in the session since it was last stored.
  /// @return false when it was not stored because it is no longer this
  ///         store's (removed, or changed by another replica; it is then
  ///         dropped and read again by the next find)
  /// @throws StorageError when it cannot be written
  bool save(Session& session);

  /// Stores every changed session; one that cannot be written is logged and
  /// left changed, for the next flush.
  void flush();

  /// Removes the sessions unused for longer than the idle expiry, except
  /// kept ones: in the medium (one statement for PostgreSQL), or among
  /// those held in memory only.
  /// @return how many were removed
  std::size_t expireIdle();

  /// Medium::claim (a map in memory only).
  std::string claim(const std::string& key, const std::string& value,
                    const std::string& expected = "");
  /// Medium::lease and release (always granted in memory only).
  bool lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl);
  void release(const std::string& key, const std::string& owner);

  /// Whether sessions are kept beyond this process.
  bool persistent() const { return medium_ != nullptr; }

  /// Called with every session read from the medium, once it is held (the
  /// weights service restarts the jobs of handles stored without weights);
  /// an empty function: nothing.
  using LoadHook = std::function<void(const std::shared_ptr<Session>&)>;
  void setLoadHook(LoadHook hook);

 private:
  /// What this process last stored of one held session.
  struct Record {
    /// Serializes the session's writes; guards the members below.
    std::mutex mutex;
    /// No longer this store's (removed, or superseded by another replica):
    /// never written again.
    bool removed = false;
    /// The medium's version of the copy held.
    std::uint64_t version = 0;
    /// Session::State::version last stored.
    std::uint64_t stateVersion = 0;
    /// The parts as last stored (poses by identity).
    std::vector<MeshPin> pins;
    std::shared_ptr<const Eigen::MatrixX2d> pose;
    bool poseFromDeform = false;
    std::uint64_t handlesGeneration = 0, weightsVersion = 0;
    std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses;
    /// When this process last marked the session used in the medium.
    std::chrono::steady_clock::time_point touched{};

    /// Takes `state` as what is stored.
    void remember(const Session::State& state);
  };
  struct Entry {
    std::shared_ptr<Session> session;
    std::shared_ptr<Record> record;
  };

  /// A record of what `session` holds now, as stored at `version`.
  static std::shared_ptr<Record> recordOf(const Session& session, std::uint64_t version);
  std::shared_ptr<Record> heldRecord(const Session& session) const;
  /// Reads the session from the medium into the table (unless another
  /// request read it first); null when there is none.
  std::shared_ptr<Session> load(const std::string& id);
  /// Drops `session` from the table if it is still the one held there.
  void forget(const Session& session);
  bool save(Session& session, Record& record);
  /// Marks a held session used in the medium when the last mark is older
  /// than a quarter of the idle expiry.
  void touch(const std::string& id, Record& record);
  std::string newId();
  /// Remembers (or, when the removal failed, forgets) a removed id; with
  /// mutex_ held.
  void rememberRemoved(const std::string& id);

  const std::unique_ptr<Medium> medium_;
  const std::chrono::seconds idleExpiry_;

  mutable std::mutex mutex_;  // guards sessions_, settings_, removed_, loadHook_ and random_
  std::map<std::string, Entry> sessions_;
  std::map<std::string, std::string> settings_;
  /// Ids this process removed lately (the last kRemembered, oldest first),
  /// so that a lookup that read a session just before its removal does not
  /// bring it back.
  std::set<std::string> removed_;
  std::deque<std::string> removedOrder_;
  static constexpr std::size_t kRemembered = 10'000;
  LoadHook loadHook_;
  std::random_device random_;
};

/// A failed write (StorageError) as the client is to see it: DiskFull for a
/// full disk or quota, Unavailable for any other error.
StorageFailure storageFailureOf(const StorageError& e);

}  // namespace deform::server

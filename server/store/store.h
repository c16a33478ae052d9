#pragma once
/// Where sessions are kept: the seam between the session table the server
/// uses (SessionStore, server/session_store.h) and the medium that keeps
/// sessions across restarts and shares them between replicas.

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "server/session.h"
#include "server/session_errors.h"
#include "server/session_file.h"

namespace deform::server {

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

/// The sessions held by this process and their stored copies.
///
/// An implementation keeps whatever bookkeeping its medium needs (what was
/// last written, what another replica changed) to itself, keyed by session;
/// sessions hold domain state only. Every member function may be called
/// concurrently.
class Store {
 public:
  virtual ~Store() = default;

  /// Adds a session with a new id (128 random bits as 32 hex digits) and
  /// stores it (the image first) before it is visible; a failed write leaves
  /// nothing behind.
  /// @param image         the picture of a cut-out, or null
  /// @param encodedImage  that picture's bytes as uploaded (stored as they are)
  /// @throws StorageFailure when it cannot be stored
  virtual std::shared_ptr<Session> create(std::string name, Mesh2 mesh, MeshReport report,
                                          std::shared_ptr<const ImageRgba8> image,
                                          std::string_view encodedImage) = 0;

  /// The session, or null; marks it used. The stored copy decides: a
  /// session is read from it when it is not held or when another replica
  /// changed it, and forgotten when it is gone.
  virtual std::shared_ptr<Session> find(const std::string& id) = 0;

  /// Whether `session` is the one held under its id (it was neither removed
  /// nor replaced by a newer stored copy); does not consult the medium.
  virtual bool holds(const std::shared_ptr<Session>& session) const = 0;

  /// Removes the session and its stored copy, for good: no replica serves
  /// or writes it again. False when there was none.
  virtual bool remove(const std::string& id) = 0;

  /// All sessions held, ordered by name then id.
  virtual std::vector<std::shared_ptr<Session>> list() const = 0;
  virtual std::size_t size() const = 0;

  /// Stores the session if it changed since it was last stored.
  /// @return false when it was not stored because it is no longer this
  ///         store's (removed, or changed by another replica; it is then
  ///         dropped and read again by the next find)
  /// @throws StorageError when it cannot be written
  virtual bool save(Session& session) = 0;

  /// Stores every changed session; one that cannot be written is logged and
  /// left changed, for the next flush.
  virtual void flush() = 0;

  /// Whether another replica sharing the medium used the session within the
  /// last `window` (so that it is not expired under that replica's feet).
  virtual bool usedElsewhereWithin(const std::string& id, std::chrono::seconds window) const = 0;
};

/// A failed write (StorageError) as the client is to see it: DiskFull for a
/// full disk or quota, Unavailable for any other error.
StorageFailure storageFailureOf(const StorageError& e);

/// The store the options ask for: FileStore (in memory only when the data
/// directory is empty).
/// @throws std::filesystem::filesystem_error when the data directory cannot be created
std::unique_ptr<Store> openStore(const SessionStoreOptions& options);

}  // namespace deform::server

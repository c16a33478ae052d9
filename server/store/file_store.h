#pragma once
/// The store on a file system: one directory of session files that several
/// processes may share.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>

#include "server/store/store.h"

namespace deform::server {

/// Sessions in <dataDir>/shapes/ (server/session_file.h is their format), or
/// in memory only when the data directory is empty.
///
/// Files are written atomically (temporary file + rename). Weights are
/// written to their own binary file when they change (before the session
/// file that names them by checksum), not with every pose.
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
/// was in flight when it was deleted. find() reads a session it does not hold
/// from its file, and reads a held one again when its file was rewritten by
/// another process (one stat per lookup), or forgets it when the file was
/// removed. Deformers of restored pins are rebuilt lazily by the first
/// deform, which keeps start-up time independent of how many factorizations
/// the store holds. Weights are read back as stored; a session whose weights
/// file is missing or does not match keeps its handles without weights
/// (State::skinning null) for the caller to recompute.
class FileStore final : public Store {
 public:
  /// Loads every stored session.
  /// @throws std::filesystem::filesystem_error when the data directory cannot be created
  explicit FileStore(SessionStoreOptions options);

  std::shared_ptr<Session> create(std::string name, Mesh2 mesh, MeshReport report,
                                  std::shared_ptr<const ImageRgba8> image,
                                  std::string_view encodedImage) override;
  std::shared_ptr<Session> find(const std::string& id) override;
  bool holds(const std::shared_ptr<Session>& session) const override;
  bool remove(const std::string& id) override;
  std::vector<std::shared_ptr<Session>> list() const override;
  std::size_t size() const override;
  bool save(Session& session) override;
  void flush() override;
  bool usedElsewhereWithin(const std::string& id, std::chrono::seconds window) const override;

 private:
  /// Identity of a session file: a different one means another process
  /// rewrote it. All zero before the first write.
  struct FileStamp {
    std::uint64_t device = 0, inode = 0, size = 0;
    std::int64_t mtimeNs = 0;
    bool operator==(const FileStamp& o) const {
      return device == o.device && inode == o.inode && size == o.size && mtimeNs == o.mtimeNs;
    }
  };
  /// What this process knows of one held session's files.
  struct FileRecord {
    /// Serializes writes of the session's files; guards the members below.
    std::mutex mutex;
    /// No longer this store's (removed, or superseded by another process):
    /// never written again.
    bool removed = false;
    /// Session::State::version and weightsVersion last written, and the
    /// checksum of that weights file.
    std::uint64_t savedVersion = 0, savedWeightsVersion = 0;
    std::string savedWeightsChecksum;
    /// The session file as this process last wrote or read it.
    FileStamp stamp;
    /// Wall-clock time at which this process last refreshed the file's
    /// modification time as a sign of use.
    std::chrono::system_clock::time_point touched{};
    /// Checksum of the stored image file ("" when none); set before the
    /// session is visible, never changed.
    std::string imageChecksum;
  };
  struct Entry {
    std::shared_ptr<Session> session;
    std::shared_ptr<FileRecord> file;
  };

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
  void write(const std::filesystem::path& path, const std::string& content) const;
  /// Reads the session file of `id` into a new session and its record.
  /// @throws std::exception when it cannot be read or does not validate
  Entry loadFile(const std::string& id);
  /// find() against the data directory: `held` (possibly empty) checked
  /// against the file of `id`.
  std::shared_ptr<Session> reconcile(const std::string& id, Entry held);
  /// The record of `session` if it is the one held under its id, else null.
  std::shared_ptr<FileRecord> recordOf(const Session& session) const;
  /// Drops `session` from the table if it is still the one held there.
  void forget(const Session& session);
  /// save() with the session's record (locks it).
  bool save(Session& session, FileRecord& file);
  /// Writes the weights file, if the weights changed, and the session file.
  void writeFiles(Session& session, const Session::State& state, FileRecord& file);
  /// Records the session file's identity after this process wrote or read
  /// it (with the record's mutex held).
  void recordStamp(const std::string& id, FileRecord& file) const;
  /// Refreshes the session file's modification time when it is used and the
  /// last refresh is older than a quarter of the idle expiry.
  void touchFile(const std::string& id, FileRecord& file);
  /// Deletes the files of a removed session, the tombstone first.
  void removeFiles(const std::string& id);
  std::filesystem::path fileOf(const std::string& id, const char* extension) const;
  std::string newId();

  const SessionStoreOptions options_;

  mutable std::mutex mutex_;  // guards sessions_, deleted_ and random_
  std::map<std::string, Entry> sessions_;
  /// Ids deleted while this process ran: never read back from disk, nor
  /// written again by a request that held the session when it was deleted.
  std::set<std::string> deleted_;
  std::random_device random_;
};

}  // namespace deform::server

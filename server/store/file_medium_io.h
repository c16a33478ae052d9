#pragma once
/// The POSIX pieces of FileMedium: file identities, reads that tell a
/// missing file from a failing one, and locks shared between processes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "server/session_file.h"

namespace deform::server {

/// The files of a session's directory (server/store/file_medium.h).
inline constexpr const char* kManifest = "session.json";
inline constexpr const char* kKeep = "keep";
inline constexpr const char* kUsed = "used";
inline constexpr const char* kLock = "lock";

/// Whether a session id can name a directory: no separator, not hidden
/// (hidden names are the medium's own).
bool usableId(const std::string& id);

/// A key as a file name: letters, digits, '-' and '_' kept, anything else
/// written as %XX (so two keys never share a file).
std::string fileNameOf(const std::string& key);

/// What changes when a file is replaced or rewritten: a rename over it (every
/// atomic write) gives a new inode.
struct FileIdentity {
  std::uint64_t device = 0, inode = 0, size = 0;
  std::int64_t mtimeNs = 0;
  bool operator==(const FileIdentity& o) const {
    return device == o.device && inode == o.inode && size == o.size && mtimeNs == o.mtimeNs;
  }
  bool operator!=(const FileIdentity& o) const { return !(*this == o); }
};

/// One stat. nullopt when there is no such file.
/// @throws StorageError on any other failure
std::optional<FileIdentity> identityOf(const std::filesystem::path& path);

/// Reads a whole file; nullopt when there is no such file.
/// @param identity  set to the identity of the file read, when not null
/// @throws StorageError on any other failure
std::optional<std::string> readIfExists(const std::filesystem::path& path,
                                        FileIdentity* identity = nullptr);

/// A StorageError naming `path` and the errno.
StorageError storageError(const std::string& what, const std::filesystem::path& path, int error);

/// Flushes a directory's entries (renames into it) to disk; best effort, as
/// some file systems refuse to fsync a directory.
void syncDirectory(const std::filesystem::path& directory);

/// 16 random hex digits, for temporary names no other process picks.
std::string randomSuffix();

/// An exclusive lock on a file shared by the processes (an open file
/// description lock, so also between threads of one process), held until
/// destruction.
class FileLock {
 public:
  /// Opens `path` (creating it when `create`) and waits for the lock.
  /// @throws StorageError when it cannot be opened (but for a missing file
  ///         when not `create`: held() is then false) or locked
  FileLock(const std::filesystem::path& path, bool create);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

  bool held() const { return fd_ >= 0; }
  /// Whether the file locked is still the one at `path` (not removed or
  /// replaced since it was opened).
  bool stillAt(const std::filesystem::path& path) const;

 private:
  int fd_ = -1;
};

}  // namespace deform::server

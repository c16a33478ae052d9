#pragma once
/// The medium on a file system: one directory per session, which several
/// processes may share.

#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <string>

#include "proto/json_text.h"
#include "server/store/file_medium_io.h"
#include "server/store/medium.h"

namespace deform::server {

/// Sessions in <dataDir>/shapes/<id>/:
///
///   session.json         the manifest: {"format": "deform-session",
///                        "version": 2, "revision": the session's version,
///                        "id", "name", "vertex_count", "triangle_count",
///                        "components", "mesh": file, "image": file,
///                        "pins": [...], "pose": file, "pose_from_deform",
///                        "handles": [...], "weights": {"file", report...},
///                        "poses": {"<name>": file, ...}} (server/store/part_text.h
///                        for pins, handles and the report)
///   mesh-<checksum>.bin, pose-…, weights-…, poses-…  the binary parts
///                        (server/store/blob.h), named by their content's
///                        checksumOf, so a write adds the parts it changes
///                        and the manifest, and rewrites nothing else
///   image-<checksum>     the uploaded picture's bytes
///   keep                 present for a session exempt from idle expiry
///   used                 its modification time is the last use
///   lock                 locked (F_OFD_SETLKW) by every write and removal
///
/// A new session is built under a hidden name and renamed into place, so it
/// appears whole or not at all. A write, under the lock, compares the
/// manifest's revision, adds its parts, replaces the manifest atomically
/// and removes the parts it no longer names. Readers take no lock: they
/// read the manifest, then its parts, and begin again when a part was
/// removed by a write meanwhile. A removal renames the directory away under
/// the lock, so no reader or writer sees it again, here or in another
/// process, before or after a restart.
///
/// Sessions FileStore wrote (<id>.json, server/store/legacy_sessions.h) are
/// listed and counted as they are, and converted into this layout when they
/// are first read.
///
/// Settings (claim) are files in <dataDir>/settings/, leases in
/// <dataDir>/leases/. Damaged sessions are moved to <dataDir>/quarantine/.
class FileMedium final : public Medium {
 public:
  using WriteFile = std::function<void(const std::filesystem::path&, const std::string&)>;

  /// Creates the directories; reads nothing, so that start-up time does not
  /// grow with the number of stored sessions.
  /// @param writeFile  writes a file atomically (writeFileAtomically when
  ///                   empty): every file the medium writes goes through it
  /// @throws std::filesystem::filesystem_error when a directory cannot be created
  explicit FileMedium(std::filesystem::path dataDir, WriteFile writeFile = {});

  void insert(const NewSession& session) override;
  std::optional<StoredSession> read(const std::string& id) override;
  Outcome write(const std::string& id, std::uint64_t version, const SessionDelta& delta) override;
  bool remove(const std::string& id) override;
  /// One stat of the manifest for the version this process last read or
  /// wrote; a read of the manifest for another.
  bool changedSince(const std::string& id, std::uint64_t version) override;
  void touch(const std::string& id) override;
  /// Scans the directory. O(sessions).
  std::vector<std::string> expire(std::chrono::seconds idle) override;
  /// Scans the directory and reads the page's manifests.
  SummaryPage list(std::size_t limit, const std::string& after) override;
  /// Scans the directory. O(sessions).
  std::size_t count() override;
  /// Under a lock file beside the setting's file.
  std::string claim(const std::string& key, const std::string& value,
                    const std::string& expected = "") override;
  bool lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) override;
  void release(const std::string& key, const std::string& owner) override;

 private:
  std::filesystem::path directoryOf(const std::string& id) const;
  void writeFile(const std::filesystem::path& path, const std::string& content) const;
  /// Builds a session's directory under a hidden name and renames it into
  /// place; `state` (null for a new session) gives the parts beyond the mesh
  /// and picture.
  void create(const SessionSummary& summary, const Mesh2& mesh, std::string_view image, bool keep,
              const StoredSession* state);
  /// read() of the session's directory; nullopt when there is none.
  std::optional<StoredSession> readDirectory(const std::string& id);
  /// Converts a FileStore session into a directory, unless another process
  /// did; what was left out.
  /// @throws DamagedSession when it does not parse (it is quarantined)
  std::vector<std::string> migrate(const std::string& id);
  /// Renames the directory of `id` to `target` under its lock, if
  /// `stillWanted` (evaluated under the lock) agrees.
  /// @return whether it was moved
  bool moveDirectory(const std::string& id, const std::filesystem::path& target,
                     const std::function<bool()>& stillWanted = {});
  /// remove() of the directory and the FileStore files, if `stillWanted`.
  bool removeSession(const std::string& id, const std::function<bool()>& stillWanted);
  [[noreturn]] void quarantine(const std::string& id, const std::string& reason);
  /// Writes the manifest's parts that `delta` changes and replaces the
  /// manifest, then removes the parts it no longer names. Lock held.
  void writeParts(const std::string& id, proto::Json manifest, const SessionDelta& delta);
  void collectGarbage(const std::filesystem::path& directory, const proto::Json& manifest);
  void remember(const std::string& id, std::uint64_t version, const FileIdentity& identity);
  /// The summary list() gives of `id`, converting a FileStore session;
  /// nullopt when it is gone or damaged (a read quarantines it).
  std::optional<SessionSummary> listedSummary(const std::string& id);
  /// Every session's id, sorted.
  std::set<std::string> ids();

  const std::filesystem::path dataDir_, shapes_;
  const WriteFile writeFile_;

  std::mutex mutex_;  // guards seen_
  /// The version of each session this medium last read or wrote, and the
  /// identity its manifest had then.
  std::map<std::string, std::pair<std::uint64_t, FileIdentity>> seen_;
};

}  // namespace deform::server

#pragma once
/// The on-disk form of a session: one JSON file per session,
///
///   {"format": "deform-session", "version": 1, "id": "...", "name": "...",
///    "mesh": {"vertices": [[x, y], ...], "triangles": [[i, j, k], ...]},
///    "pins": [i, ...], "pose": [[x, y], ...], "pose_from_deform": bool,
///    "handles": [{"type", "vertices", "rest_from", "rest_to"}, ...],
///    "weights": {"checksum": "<16 hex digits>", "kkt_residual", "iterations",
///                "milliseconds"}}
///
/// A shape made from a picture also has
///
///   "image": {"width", "height", "checksum": "<16 hex digits>"}
///
/// naming the uploaded image file <id>.image (the bytes as uploaded, in any
/// format decodeImage reads) by its FNV-1a hash.
///
/// and a session with stored poses
///
///   "poses": {"<name>": [[x, y], ...], ...}
///
/// "handles", "weights", "image" and "poses" are optional (files written before skinning have
/// neither); "weights" is there when the handles' weights are stored in the
/// binary side file <id>.weights:
///
///   bytes 0–7    "DFWGHT01"
///   bytes 8–23   #V and #H, little-endian uint64
///   then         #V×#H float64 weights, little-endian, row-major
///
/// and "checksum" is the FNV-1a hash of that whole file, which ties the two
/// files together (a crash between their writes leaves a mismatch, not wrong
/// weights). Numbers are written with round-trip precision, so a pose reads
/// back exactly.

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/skinning/handles.h"
#include "proto/skinning_codec.h"

namespace deform::server {

/// The "weights" member of a session file.
struct WeightsRecord {
  /// checksumOf the weights file.
  std::string checksum;
  proto::WeightsReport report;
};

/// The "image" member of a session file.
struct ImageRecord {
  /// checksumOf the image file.
  std::string checksum;
  int width = 0, height = 0;
};

/// A session as read back from disk (not yet validated against its mesh).
struct SessionRecord {
  std::string id;
  std::string name;
  Mesh2 mesh;
  std::vector<MeshPin> pins;
  /// #V×2; empty when the file's pose could not be read (it held a null,
  /// say), for the caller to replace by the rest pose.
  Eigen::MatrixX2d pose;
  bool poseFromDeform = false;
  /// #H skinning handles (possibly none).
  std::vector<Handle> handles;
  /// Present when the handles' weights are stored.
  std::optional<WeightsRecord> weights;
  /// Present for a shape made from a picture.
  std::optional<ImageRecord> image;
  /// Stored poses by name (not yet checked against the mesh).
  std::map<std::string, Eigen::MatrixX2d> poses;
  /// What could not be read and was left out (the pose, stored poses), for
  /// the caller to log; the rest of the session is intact.
  std::vector<std::string> damage;
};

/// Serializes a session. O(#V + #F + handle vertices).
/// @param weights  the stored weights of `handles`, or null when they are not stored
/// @param image    the stored image, or null for a shape without one
std::string encodeSessionFile(const std::string& id, const std::string& name, const Mesh2& mesh,
                              const std::vector<MeshPin>& pins, const Eigen::MatrixX2d& pose,
                              bool poseFromDeform, const std::vector<Handle>& handles = {},
                              const WeightsRecord* weights = nullptr,
                              const ImageRecord* image = nullptr,
                              const std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>>*
                                  poses = nullptr);

/// Parses a session file. A pose or stored pose that cannot be read (a null
/// coordinate written by an earlier version, say) is left out and named in
/// `damage`, so that one bad pose does not make the whole session unreadable.
/// @throws std::exception (proto::ApiError naming the field) on anything else
///         malformed; the caller decides what to do with the file
SessionRecord decodeSessionFile(const std::string& text);

/// The weights file of #V×#H weights. O(#V·#H).
std::string encodeWeightsFile(const Eigen::MatrixXd& weights);

/// Parses a weights file.
/// @param rows, columns  the expected #V and #H
/// @throws std::runtime_error when it is malformed, of another size or holds
///         a non-finite number
Eigen::MatrixXd decodeWeightsFile(std::string_view bytes, Eigen::Index rows, Eigen::Index columns);

/// FNV-1a 64-bit hash of `bytes` as 16 lowercase hex digits. O(size).
std::string checksumOf(std::string_view bytes);

/// A file of the store could not be written (or removed).
struct StorageError : std::runtime_error {
  StorageError(const std::string& message, int error)
      : std::runtime_error(message), error(error) {}
  /// The errno of the failure: ENOSPC or EDQUOT for a full disk.
  int error;
};

/// Writes `content` to `path` so that readers see the old or the new file,
/// never a partial one: a temporary file in the same directory is written,
/// flushed to disk and renamed over `path`.
/// @throws StorageError on an I/O error (the temporary file is removed)
void writeFileAtomically(const std::filesystem::path& path, const std::string& content);

/// Reads a whole file.
/// @throws std::runtime_error when it cannot be read
std::string readFile(const std::filesystem::path& path);

/// Suffix of the temporary files writeFileAtomically leaves behind when the
/// process dies mid-write.
inline constexpr const char* kTemporarySuffix = ".tmp";

}  // namespace deform::server

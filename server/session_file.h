#pragma once
/// The on-disk form of a session: one JSON file per session,
///
///   {"format": "deform-session", "version": 1, "id": "...", "name": "...",
///    "mesh": {"vertices": [[x, y], ...], "triangles": [[i, j, k], ...]},
///    "pins": [i, ...], "pose": [[x, y], ...], "pose_from_deform": bool}
///
/// Numbers are written with round-trip precision, so a pose reads back exactly.

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace deform::server {

/// A session as read back from disk (not yet validated against its mesh).
struct SessionRecord {
  std::string id;
  std::string name;
  Mesh2 mesh;
  std::vector<int> pins;
  /// #V×2.
  Eigen::MatrixX2d pose;
  bool poseFromDeform = false;
};

/// Serializes a session. O(#V + #F).
std::string encodeSessionFile(const std::string& id, const std::string& name, const Mesh2& mesh,
                              const std::vector<int>& pins, const Eigen::MatrixX2d& pose,
                              bool poseFromDeform);

/// Parses a session file.
/// @throws std::exception (proto::ApiError naming the field) on anything
///         malformed; the caller decides whether to skip the file
SessionRecord decodeSessionFile(const std::string& text);

/// Writes `content` to `path` so that readers see the old or the new file,
/// never a partial one: a temporary file in the same directory is written,
/// flushed to disk and renamed over `path`.
/// @throws std::runtime_error on an I/O error (the temporary file is removed)
void writeFileAtomically(const std::filesystem::path& path, const std::string& content);

/// Reads a whole file.
/// @throws std::runtime_error when it cannot be read
std::string readFile(const std::filesystem::path& path);

/// Suffix of the temporary files writeFileAtomically leaves behind when the
/// process dies mid-write.
inline constexpr const char* kTemporarySuffix = ".tmp";

}  // namespace deform::server

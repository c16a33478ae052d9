#pragma once
/// The binary form of a session's large parts (mesh, pose, stored poses,
/// weights), the same in every medium:
///
///   bytes 0–7     magic: "DFMESH01", "DFPOSE01" or "DFWGHT02"
///   bytes 8–23    rows and columns, little-endian uint64
///   then          the payload, little-endian, row-major: float64 values
///                 (a mesh: #V×2 float64 vertices, then #F×3 int32
///                 triangles; its columns field is 2)
///   last 8 bytes  FNV-1a 64-bit hash of everything before, little-endian
///
/// so that a truncated or damaged part is recognized, never read as wrong
/// numbers.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/mesh/mesh.h"

namespace deform::server {

/// O(#V + #F).
std::string encodeMeshBlob(const Mesh2& mesh);
/// @throws std::runtime_error when the bytes are not a whole mesh blob (bad
///         magic, sizes, checksum) or hold a non-finite coordinate
Mesh2 decodeMeshBlob(std::string_view bytes);

/// A pose or stored pose, #V×2. O(#V).
std::string encodePoseBlob(const Eigen::MatrixX2d& pose);
/// @param rows  the expected #V
/// @throws std::runtime_error as decodeMeshBlob, or when it has another size
Eigen::MatrixX2d decodePoseBlob(std::string_view bytes, Eigen::Index rows);

/// Skinning weights, #V×#H. O(#V·#H).
std::string encodeWeightsBlob(const Eigen::MatrixXd& weights);
/// @throws std::runtime_error as decodePoseBlob
Eigen::MatrixXd decodeWeightsBlob(std::string_view bytes, Eigen::Index rows, Eigen::Index columns);

/// The pieces of the layout, shared with the session file's weights
/// (server/session_file.h): a little-endian uint64 at `out` / from `in`, and
/// the FNV-1a 64-bit hash. O(size).
void putUint64(std::uint64_t value, char* out);
std::uint64_t getUint64(const char* in);
std::uint64_t fnv1a64(std::string_view bytes);

}  // namespace deform::server

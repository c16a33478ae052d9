#pragma once
/// Binary vertex blocks: the compact alternative to `[[x, y], ...]`, and
/// binary matrices (skinning weights) laid out the same way.
///
/// Layout: #V×2 IEEE-754 numbers, little-endian, row-major
/// (x0 y0 x1 y1 ... x(n−1) y(n−1)), no header; the count follows from the
/// size (size = #V · 2 · sizeof(dtype)). The dtype is float64 (8 bytes,
/// default) or float32 (4 bytes); over HTTP it is chosen by the query
/// parameter `dtype` and echoed in the `X-Dtype` response header.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>

namespace deform::proto {

enum class Dtype { Float64, Float32 };

/// "float64" or "float32".
const char* dtypeName(Dtype dtype);
/// Bytes per number: 8 or 4.
std::size_t dtypeSize(Dtype dtype);

/// Parses a dtype name; no value means float64.
/// @throws ApiError 400 invalid_field "/dtype" on any other name
Dtype parseDtype(const std::optional<std::string>& name);

/// Encodes #V×2 positions. O(#V). Float32 rounds to nearest.
std::string encodeVertices(const Eigen::MatrixX2d& vertices, Dtype dtype);

/// Decodes a vertex block.
/// @param bytes    the block
/// @param pointer  JSON pointer of the array the block stands for ("/targets")
/// @return #V×2 positions
/// @throws ApiError 400 invalid_field `pointer` when the size is not a
///         multiple of 2·sizeof(dtype); 422 invalid_geometry "<pointer>/i" on a
///         non-finite number in row i
Eigen::MatrixX2d decodeVertices(std::string_view bytes, Dtype dtype, const std::string& pointer);

/// Encodes a #rows×#cols matrix (e.g. #V×#H weights) row-major, little-endian,
/// no header: the vertex-block layout with #cols numbers per row. O(rows·cols).
std::string encodeMatrix(const Eigen::MatrixXd& matrix, Dtype dtype);

/// Decodes a row-major block of `columns` numbers per row. Values are not
/// checked (the caller decides whether non-finite numbers are an error).
/// @param columns  ≥ 1
/// @throws ApiError 400 invalid_field `pointer` when the size is not a
///         multiple of columns·sizeof(dtype)
Eigen::MatrixXd decodeMatrix(std::string_view bytes, Eigen::Index columns, Dtype dtype,
                             const std::string& pointer);

}  // namespace deform::proto

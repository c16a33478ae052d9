#include "proto/binary.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "proto/errors.h"

namespace deform::proto {
namespace {

// Byte order is handled by assembling integers byte by byte, so the code is
// the same on little- and big-endian hosts; compilers turn it into plain loads.

void storeLittleEndian(std::uint64_t bits, int bytes, char* out) {
  for (int i = 0; i < bytes; ++i) out[i] = static_cast<char>((bits >> (8 * i)) & 0xff);
}

std::uint64_t loadLittleEndian(const char* in, int bytes) {
  std::uint64_t bits = 0;
  for (int i = 0; i < bytes; ++i)
    bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[i])) << (8 * i);
  return bits;
}

void encodeNumber(double value, Dtype dtype, char* out) {
  if (dtype == Dtype::Float64) {
    std::uint64_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    storeLittleEndian(bits, 8, out);
  } else {
    const float narrow = static_cast<float>(value);
    std::uint32_t bits;
    std::memcpy(&bits, &narrow, sizeof bits);
    storeLittleEndian(bits, 4, out);
  }
}

double decodeNumber(const char* in, Dtype dtype) {
  if (dtype == Dtype::Float64) {
    const std::uint64_t bits = loadLittleEndian(in, 8);
    double value;
    std::memcpy(&value, &bits, sizeof value);
    return value;
  }
  const auto bits = static_cast<std::uint32_t>(loadLittleEndian(in, 4));
  float value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

}  // namespace

const char* dtypeName(Dtype dtype) { return dtype == Dtype::Float64 ? "float64" : "float32"; }

std::size_t dtypeSize(Dtype dtype) { return dtype == Dtype::Float64 ? 8 : 4; }

Dtype parseDtype(const std::optional<std::string>& name) {
  if (!name || *name == "float64") return Dtype::Float64;
  if (*name == "float32") return Dtype::Float32;
  throw invalidField("/dtype", "dtype must be \"float64\" or \"float32\", not \"" + *name + "\"");
}

std::string encodeVertices(const Eigen::MatrixX2d& vertices, Dtype dtype) {
  const std::size_t size = dtypeSize(dtype);
  std::string bytes(static_cast<std::size_t>(vertices.rows()) * 2 * size, '\0');
  char* out = bytes.data();
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    encodeNumber(vertices(i, 0), dtype, out);
    encodeNumber(vertices(i, 1), dtype, out + size);
    out += 2 * size;
  }
  return bytes;
}

Eigen::MatrixX2d decodeVertices(std::string_view bytes, Dtype dtype, const std::string& pointer) {
  const std::size_t size = dtypeSize(dtype);
  if (bytes.size() % (2 * size) != 0)
    throw invalidField(
        pointer, "a " + std::string(dtypeName(dtype)) + " vertex block must be a multiple of " +
                     std::to_string(2 * size) + " bytes, got " + std::to_string(bytes.size()));
  const auto rows = static_cast<Eigen::Index>(bytes.size() / (2 * size));
  Eigen::MatrixX2d vertices(rows, 2);
  const char* in = bytes.data();
  for (Eigen::Index i = 0; i < rows; ++i) {
    for (int k = 0; k < 2; ++k) {
      const double value = decodeNumber(in, dtype);
      if (!std::isfinite(value))
        throw invalidGeometry(pointer + "/" + std::to_string(i) + "/" + std::to_string(k),
                              "coordinates must be finite");
      vertices(i, k) = value;
      in += size;
    }
  }
  return vertices;
}

std::string encodeMatrix(const Eigen::MatrixXd& matrix, Dtype dtype) {
  const std::size_t size = dtypeSize(dtype);
  std::string bytes(static_cast<std::size_t>(matrix.size()) * size, '\0');
  char* out = bytes.data();
  for (Eigen::Index i = 0; i < matrix.rows(); ++i)
    for (Eigen::Index j = 0; j < matrix.cols(); ++j) {
      encodeNumber(matrix(i, j), dtype, out);
      out += size;
    }
  return bytes;
}

Eigen::MatrixXd decodeMatrix(std::string_view bytes, Eigen::Index columns, Dtype dtype,
                             const std::string& pointer) {
  const std::size_t size = dtypeSize(dtype);
  const std::size_t rowBytes = static_cast<std::size_t>(std::max<Eigen::Index>(columns, 1)) * size;
  if (bytes.size() % rowBytes != 0)
    throw invalidField(pointer, "a " + std::string(dtypeName(dtype)) + " block of " +
                                    std::to_string(columns) + " columns must be a multiple of " +
                                    std::to_string(rowBytes) + " bytes, got " +
                                    std::to_string(bytes.size()));
  const auto rows = static_cast<Eigen::Index>(bytes.size() / rowBytes);
  Eigen::MatrixXd matrix(rows, columns);
  const char* in = bytes.data();
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < columns; ++j) {
      matrix(i, j) = decodeNumber(in, dtype);
      in += size;
    }
  return matrix;
}

}  // namespace deform::proto

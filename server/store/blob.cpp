#include "server/store/blob.h"

#include <stdexcept>

#include "proto/binary.h"

namespace deform::server {
namespace {

constexpr std::string_view kMeshMagic = "DFMESH01";
constexpr std::string_view kPoseMagic = "DFPOSE01";
constexpr std::string_view kWeightsMagic = "DFWGHT02";
constexpr std::size_t kHeaderBytes = 24;
constexpr std::size_t kTrailerBytes = 8;

std::string encodeBlob(std::string_view magic, std::uint64_t rows, std::uint64_t columns,
                       const std::string& payload, std::size_t reserve = 0) {
  std::string bytes(kHeaderBytes, '\0');
  bytes.reserve(kHeaderBytes + payload.size() + reserve + kTrailerBytes);
  bytes.replace(0, magic.size(), magic);
  putUint64(rows, bytes.data() + 8);
  putUint64(columns, bytes.data() + 16);
  bytes += payload;
  return bytes;
}

void sealBlob(std::string& bytes) {
  char trailer[kTrailerBytes];
  putUint64(fnv1a64(bytes), trailer);
  bytes.append(trailer, kTrailerBytes);
}

/// A blob's header and payload, its magic and checksum checked.
struct OpenedBlob {
  std::uint64_t rows = 0, columns = 0;
  std::string_view payload;
};

OpenedBlob openBlob(std::string_view bytes, std::string_view magic, const char* what) {
  if (bytes.size() < kHeaderBytes + kTrailerBytes || bytes.substr(0, magic.size()) != magic)
    throw std::runtime_error(std::string("not a ") + what + " blob");
  const std::size_t end = bytes.size() - kTrailerBytes;
  if (fnv1a64(bytes.substr(0, end)) != getUint64(bytes.data() + end))
    throw std::runtime_error(std::string("the ") + what + " blob's checksum does not match");
  return {getUint64(bytes.data() + 8), getUint64(bytes.data() + 16),
          bytes.substr(kHeaderBytes, end - kHeaderBytes)};
}

/// The row-major float64 block of a blob, its size checked first (so that
/// no read goes past the bytes), then its values.
Eigen::MatrixXd matrixOf(std::string_view block, std::uint64_t rows, std::uint64_t columns,
                         const char* what) {
  if (columns == 0 || rows > block.size() / 8 / columns || rows * columns * 8 != block.size())
    throw std::runtime_error(std::string("the ") + what + " blob has " +
                             std::to_string(block.size()) + " bytes for " + std::to_string(rows) +
                             "×" + std::to_string(columns) + " numbers");
  Eigen::MatrixXd matrix =
      proto::decodeMatrix(block, static_cast<Eigen::Index>(columns), proto::Dtype::Float64, "");
  if (!matrix.allFinite())
    throw std::runtime_error(std::string("the ") + what + " blob holds a non-finite number");
  return matrix;
}

void checkSize(const OpenedBlob& blob, Eigen::Index rows, Eigen::Index columns, const char* what) {
  if (blob.rows != static_cast<std::uint64_t>(rows) ||
      blob.columns != static_cast<std::uint64_t>(columns))
    throw std::runtime_error(std::string("the ") + what + " blob is " + std::to_string(blob.rows) +
                             "×" + std::to_string(blob.columns) + ", not " + std::to_string(rows) +
                             "×" + std::to_string(columns));
}

}  // namespace

void putUint64(std::uint64_t value, char* out) {
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((value >> (8 * i)) & 0xff);
}

std::uint64_t getUint64(const char* in) {
  std::uint64_t value = 0;
  for (int i = 0; i < 8; ++i)
    value |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[i])) << (8 * i);
  return value;
}

std::uint64_t fnv1a64(std::string_view bytes) {
  std::uint64_t hash = 0xcbf29ce484222325ull;
  for (const char c : bytes) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 0x100000001b3ull;
  }
  return hash;
}

std::string encodeMeshBlob(const Mesh2& mesh) {
  const Eigen::Index triangles = mesh.triangles.rows();
  std::string bytes = encodeBlob(kMeshMagic, static_cast<std::uint64_t>(mesh.vertices.rows()), 2,
                                 proto::encodeMatrix(mesh.vertices, proto::Dtype::Float64),
                                 static_cast<std::size_t>(triangles) * 12);
  for (Eigen::Index f = 0; f < triangles; ++f)
    for (int k = 0; k < 3; ++k) {
      const auto index = static_cast<std::uint32_t>(mesh.triangles(f, k));
      for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<char>((index >> (8 * i)) & 0xff));
    }
  sealBlob(bytes);
  return bytes;
}

Mesh2 decodeMeshBlob(std::string_view bytes) {
  const OpenedBlob blob = openBlob(bytes, kMeshMagic, "mesh");
  if (blob.columns != 2) throw std::runtime_error("the mesh blob's vertices are not 2-D");
  if (blob.rows > blob.payload.size() / 16)
    throw std::runtime_error("the mesh blob is too short for its " + std::to_string(blob.rows) +
                             " vertices");
  const std::size_t vertexBytes = static_cast<std::size_t>(blob.rows) * 16;
  const std::string_view triangleBytes = blob.payload.substr(vertexBytes);
  if (triangleBytes.size() % 12 != 0)
    throw std::runtime_error("the mesh blob's triangles are not whole");
  Mesh2 mesh;
  mesh.vertices = matrixOf(blob.payload.substr(0, vertexBytes), blob.rows, 2, "mesh");
  mesh.triangles.resize(static_cast<Eigen::Index>(triangleBytes.size() / 12), 3);
  const auto* in = reinterpret_cast<const unsigned char*>(triangleBytes.data());
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k, in += 4)
      mesh.triangles(f, k) = static_cast<std::int32_t>(
          static_cast<std::uint32_t>(in[0]) | static_cast<std::uint32_t>(in[1]) << 8 |
          static_cast<std::uint32_t>(in[2]) << 16 | static_cast<std::uint32_t>(in[3]) << 24);
  return mesh;
}

std::string encodePoseBlob(const Eigen::MatrixX2d& pose) {
  std::string bytes = encodeBlob(kPoseMagic, static_cast<std::uint64_t>(pose.rows()), 2,
                                 proto::encodeMatrix(pose, proto::Dtype::Float64));
  sealBlob(bytes);
  return bytes;
}

Eigen::MatrixX2d decodePoseBlob(std::string_view bytes, Eigen::Index rows) {
  const OpenedBlob blob = openBlob(bytes, kPoseMagic, "pose");
  checkSize(blob, rows, 2, "pose");
  return matrixOf(blob.payload, blob.rows, 2, "pose");
}

std::string encodeWeightsBlob(const Eigen::MatrixXd& weights) {
  std::string bytes = encodeBlob(
      kWeightsMagic, static_cast<std::uint64_t>(weights.rows()),
      static_cast<std::uint64_t>(weights.cols()),
      weights.size() == 0 ? std::string() : proto::encodeMatrix(weights, proto::Dtype::Float64));
  sealBlob(bytes);
  return bytes;
}

Eigen::MatrixXd decodeWeightsBlob(std::string_view bytes, Eigen::Index rows, Eigen::Index columns) {
  const OpenedBlob blob = openBlob(bytes, kWeightsMagic, "weights");
  checkSize(blob, rows, columns, "weights");
  if (columns == 0) {
    if (!blob.payload.empty()) throw std::runtime_error("the weights blob has stray bytes");
    return Eigen::MatrixXd(rows, 0);
  }
  return matrixOf(blob.payload, blob.rows, blob.columns, "weights");
}

}  // namespace deform::server

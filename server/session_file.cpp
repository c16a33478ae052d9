#include "server/session_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "proto/binary.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "server/store/blob.h"
#include "server/store/part_text.h"

namespace deform::server {
namespace {

constexpr const char* kFormat = "deform-session";
constexpr int kVersion = 1;
constexpr std::string_view kWeightsMagic = "DFWGHT01";
constexpr std::size_t kWeightsHeaderBytes = 24;

StorageError ioError(const std::string& what, const std::filesystem::path& path, int error) {
  return StorageError(what + " " + path.string() + ": " + std::strerror(error), error);
}

}  // namespace

std::string encodeSessionFile(
    const std::string& id, const std::string& name, const Mesh2& mesh, const std::vector<MeshPin>& pins,
    const Eigen::MatrixX2d& pose, bool poseFromDeform, const std::vector<Handle>& handles,
    const WeightsRecord* weights, const ImageRecord* image,
    const std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>>* poses) {
  proto::Json file = {{"format", kFormat},
                      {"version", kVersion},
                      {"id", id},
                      {"name", name},
                      {"mesh", proto::meshJson(mesh)},
                      {"pins", pinsText(pins)},
                      {"pose", proto::verticesJson(pose)},
                      {"pose_from_deform", poseFromDeform},
                      {"handles", proto::handlesJson(handles)}};
  if (weights) {
    proto::Json record = proto::weightsReportJson(weights->report);
    record["checksum"] = weights->checksum;
    file["weights"] = std::move(record);
  }
  if (poses && !poses->empty()) {
    proto::Json stored = proto::Json::object();
    for (const auto& [name, pose] : *poses) stored[name] = proto::verticesJson(*pose);
    file["poses"] = std::move(stored);
  }
  if (image)
    file["image"] = {
        {"width", image->width}, {"height", image->height}, {"checksum", image->checksum}};
  return proto::dumpJson(file);
}

SessionRecord decodeSessionFile(const std::string& text) {
  const proto::Json file = proto::parseJson(text);
  if (!file.is_object() || file.value("format", "") != kFormat)
    throw std::runtime_error("not a session file");
  if (file.value("version", 0) != kVersion)
    throw std::runtime_error("unsupported session file version");

  SessionRecord record;
  record.id = file.at("id").get<std::string>();
  record.name = file.at("name").get<std::string>();
  const proto::Json& mesh = file.at("mesh");
  record.mesh.vertices = proto::parseVertices(mesh.at("vertices"), "/mesh/vertices");
  record.mesh.triangles = proto::parseTriangles(mesh.at("triangles"), "/mesh/triangles");
  record.pins = pinsOf(file.at("pins"));
  try {
    record.pose = proto::parseVertices(file.at("pose"), "/pose");
    if (!record.pose.allFinite()) throw std::runtime_error("it holds a non-finite coordinate");
  } catch (const std::exception& e) {
    record.pose.resize(0, 2);
    record.damage.push_back(std::string("the pose (") + e.what() + ")");
  }
  record.poseFromDeform = file.at("pose_from_deform").get<bool>();
  if (const auto handles = file.find("handles"); handles != file.end())
    record.handles = handlesOf(*handles);
  if (const auto weights = file.find("weights"); weights != file.end()) {
    record.weights =
        WeightsRecord{weights->at("checksum").get<std::string>(), weightsReportOf(*weights)};
  }
  if (const auto poses = file.find("poses"); poses != file.end())
    for (const auto& [name, pose] : poses->items()) {
      try {
        Eigen::MatrixX2d stored = proto::parseVertices(pose, "/poses/" + name);
        if (!stored.allFinite()) throw std::runtime_error("it holds a non-finite coordinate");
        record.poses.emplace(name, std::move(stored));
      } catch (const std::exception& e) {
        record.damage.push_back("stored pose \"" + name + "\" (" + e.what() + ")");
      }
    }
  if (const auto image = file.find("image"); image != file.end())
    record.image = ImageRecord{image->at("checksum").get<std::string>(),
                               image->at("width").get<int>(), image->at("height").get<int>()};
  return record;
}

std::string encodeWeightsFile(const Eigen::MatrixXd& weights) {
  std::string bytes(kWeightsHeaderBytes, '\0');
  std::copy(kWeightsMagic.begin(), kWeightsMagic.end(), bytes.begin());
  putUint64(static_cast<std::uint64_t>(weights.rows()), bytes.data() + 8);
  putUint64(static_cast<std::uint64_t>(weights.cols()), bytes.data() + 16);
  bytes += proto::encodeMatrix(weights, proto::Dtype::Float64);
  return bytes;
}

Eigen::MatrixXd decodeWeightsFile(std::string_view bytes, Eigen::Index rows, Eigen::Index columns) {
  if (bytes.size() < kWeightsHeaderBytes || bytes.substr(0, 8) != kWeightsMagic)
    throw std::runtime_error("not a weights file");
  if (getUint64(bytes.data() + 8) != static_cast<std::uint64_t>(rows) ||
      getUint64(bytes.data() + 16) != static_cast<std::uint64_t>(columns))
    throw std::runtime_error("the weights file is not " + std::to_string(rows) + "×" +
                             std::to_string(columns));
  const std::string_view block = bytes.substr(kWeightsHeaderBytes);
  if (block.size() != static_cast<std::size_t>(rows * columns) * 8)
    throw std::runtime_error("the weights file has " + std::to_string(block.size()) +
                             " bytes of weights for " + std::to_string(rows) + "×" +
                             std::to_string(columns));
  Eigen::MatrixXd weights = proto::decodeMatrix(block, columns, proto::Dtype::Float64, "");
  if (!weights.allFinite()) throw std::runtime_error("the weights file holds non-finite numbers");
  return weights;
}

std::string checksumOf(std::string_view bytes) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(fnv1a64(bytes)));
  return text;
}

void writeFileAtomically(const std::filesystem::path& path, const std::string& content) {
  std::filesystem::path temporary = path;
  temporary += kTemporarySuffix;
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw ioError("cannot create", temporary, errno);

  int error = 0;
  const char* data = content.data();
  std::size_t left = content.size();
  while (error == 0 && left > 0) {
    const ssize_t written = ::write(fd, data, left);
    if (written < 0) {
      if (errno != EINTR) error = errno;
      continue;
    }
    data += written;
    left -= static_cast<std::size_t>(written);
  }
  // Flushed before the rename, so that a crash leaves the old or the new file.
  if (error == 0 && ::fsync(fd) != 0) error = errno;
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error == 0 && ::rename(temporary.c_str(), path.c_str()) != 0) error = errno;
  if (error != 0) {
    ::unlink(temporary.c_str());
    throw ioError("cannot write", path, error);
  }

  // Make the rename itself durable; best effort, as some file systems refuse
  // to fsync a directory.
  const int dir = ::open(path.parent_path().empty() ? "." : path.parent_path().c_str(),
                         O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ioError("cannot open", path, errno);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ioError("cannot read", path, errno);
  return text.str();
}

}  // namespace deform::server

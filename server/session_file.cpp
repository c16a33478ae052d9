#include "server/session_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "proto/codec.h"
#include "proto/errors.h"

namespace deform::server {
namespace {

constexpr const char* kFormat = "deform-session";
constexpr int kVersion = 1;

std::runtime_error ioError(const std::string& what, const std::filesystem::path& path, int error) {
  return std::runtime_error(what + " " + path.string() + ": " + std::strerror(error));
}

}  // namespace

std::string encodeSessionFile(const std::string& id, const std::string& name, const Mesh2& mesh,
                              const std::vector<int>& pins, const Eigen::MatrixX2d& pose,
                              bool poseFromDeform) {
  const proto::Json file = {{"format", kFormat},
                            {"version", kVersion},
                            {"id", id},
                            {"name", name},
                            {"mesh", proto::meshJson(mesh)},
                            {"pins", pins},
                            {"pose", proto::verticesJson(pose)},
                            {"pose_from_deform", poseFromDeform}};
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
  record.pins = file.at("pins").get<std::vector<int>>();
  record.pose = proto::parseVertices(file.at("pose"), "/pose");
  record.poseFromDeform = file.at("pose_from_deform").get<bool>();
  return record;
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

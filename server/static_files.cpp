#include "server/static_files.h"

#include <algorithm>
#include <map>
#include <string>
#include <system_error>

#include "proto/errors.h"
#include "server/session_file.h"

namespace deform::server {
namespace {

bool isSafeRelativePath(const std::string& path) {
  std::size_t begin = 0;
  while (begin <= path.size()) {
    const std::size_t end = std::min(path.find('/', begin), path.size());
    const std::string segment = path.substr(begin, end - begin);
    if (segment.empty() || segment == "." || segment == ".." ||
        segment.find('\\') != std::string::npos || segment.find('\0') != std::string::npos)
      return false;
    begin = end + 1;
  }
  return true;
}

/// Whether `path` lies under `root` (both canonical).
bool isUnder(const std::filesystem::path& path, const std::filesystem::path& root) {
  auto p = path.begin();
  for (auto r = root.begin(); r != root.end(); ++r, ++p)
    if (p == path.end() || *p != *r) return false;
  return true;
}

}  // namespace

StaticFiles::StaticFiles(std::filesystem::path root) {
  std::error_code error;
  root_ = std::filesystem::canonical(root, error);
  if (error) root_.clear();
}

Response StaticFiles::serve(const Request& request) const {
  const proto::ApiError missing = proto::notFound("no such path: " + request.path);
  if (root_.empty() || request.path.empty() || request.path.front() != '/') throw missing;
  const std::string relative = request.path == "/" ? "index.html" : request.path.substr(1);
  if (!isSafeRelativePath(relative)) throw missing;

  std::error_code error;
  const std::filesystem::path file = std::filesystem::canonical(root_ / relative, error);
  if (error || !isUnder(file, root_) || !std::filesystem::is_regular_file(file, error))
    throw missing;

  Response response;
  response.contentType = contentTypeFor(file);
  response.body = readFile(file);
  response.headers.emplace_back("Cache-Control", "no-cache");
  return response;
}

const char* contentTypeFor(const std::filesystem::path& file) {
  static const std::map<std::string, const char*> types = {
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},
      {".svg", "image/svg+xml"},
      {".png", "image/png"},
      {".ico", "image/x-icon"},
      {".txt", "text/plain; charset=utf-8"},
      {".obj", "text/plain; charset=utf-8"},
      {".off", "text/plain; charset=utf-8"},
  };
  const auto it = types.find(file.extension().string());
  return it == types.end() ? "application/octet-stream" : it->second;
}

}  // namespace deform::server

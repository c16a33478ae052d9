#pragma once
/// Serving the files of one directory (the web page) over GET.

#include <filesystem>

#include "server/http.h"

namespace deform::server {

/// Serves files from a directory: "/" is index.html, "/app.js" is
/// <root>/app.js. Only regular files inside the root are served: paths with
/// "..", "." or empty segments, backslashes or NULs are refused, and the
/// resolved path (symbolic links followed) must stay under the root.
class StaticFiles {
 public:
  explicit StaticFiles(std::filesystem::path root);

  /// @throws proto::ApiError 404 not_found for anything that is not served
  Response serve(const Request& request) const;

  const std::filesystem::path& root() const { return root_; }

 private:
  std::filesystem::path root_;  // canonical, or empty when the directory is missing
};

/// Content type for a file name by its extension ("application/octet-stream"
/// for unknown ones).
const char* contentTypeFor(const std::filesystem::path& file);

}  // namespace deform::server

#pragma once
/// multipart/form-data bodies (RFC 7578, framing of RFC 2046 §5.1), without
/// sockets.

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "server/http.h"

namespace deform::server {

/// A multipart/form-data body that cannot be split into parts.
struct MultipartError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Whether a Content-Type value names multipart/form-data (any parameters).
bool isMultipartFormData(std::string_view contentType);

/// Splits a multipart/form-data body into its parts, ordered by name (parts
/// of one name keep their order). Each part needs
/// `Content-Disposition: form-data; name="..."`; its filename and
/// Content-Type are taken when given. O(body size).
/// @param contentType  the request's Content-Type, with its boundary parameter
/// @throws MultipartError on a missing or malformed boundary, a part without
///         a name, an unterminated body, or more than `maxParts` parts
std::vector<FormPart> parseMultipart(std::string_view contentType, std::string_view body,
                                     std::size_t maxParts = 1000);

}  // namespace deform::server

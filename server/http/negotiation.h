#pragma once
/// What a request sends and what it accepts: media types of Content-Type and
/// Accept, JSON bodies, and pictures uploaded as a body or a form part.

#include <optional>
#include <string>
#include <vector>

#include "core/base/image_rgba8.h"
#include "proto/json_text.h"
#include "server/http.h"

namespace deform::server {

inline constexpr const char* kOctetStream = "application/octet-stream";

/// ASCII lowercase, as media types and host names compare.
std::string lowercase(std::string text);

/// The media types of a Content-Type or Accept header, lowercase, without
/// parameters: "application/json; charset=utf-8" → {"application/json"}.
std::vector<std::string> mediaTypes(const std::string& header);

/// Whether the body is application/octet-stream.
bool isOctetStream(const Request& request);
/// Whether Accept names `type` (no wildcards: "*/*" is not a request for it).
bool accepts(const Request& request, const std::string& type);
bool acceptsOctetStream(const Request& request);

/// The JSON body; a missing Content-Type is taken as JSON.
/// @throws proto::ApiError 415 unsupported_media_type for another type;
///         400 from the JSON parser
proto::Json jsonBody(const Request& request);

/// A picture sent as the body (image/*) or as the part "image" of a form
/// (or its only file), with the parameters of the query string and of the
/// form's plain fields (which win).
struct PictureUpload {
  /// Into the request, which must outlive it.
  const std::string* bytes;
  proto::Json params;
};

/// The request's picture; nullopt when the body is neither an image nor a form.
/// @param textKeys  parameters kept as text even when they look like numbers
/// @throws proto::ApiError 400 invalid_field "/image" for a form without the picture
std::optional<PictureUpload> pictureUpload(const Request& request,
                                           const std::vector<std::string>& textKeys);

/// Decodes an uploaded picture.
/// @throws proto::ApiError 413 payload_too_large over `maxPixels`,
///         422 invalid_image when it cannot be decoded
ImageRgba8 decodePicture(const std::string& bytes, long long maxPixels);

}  // namespace deform::server

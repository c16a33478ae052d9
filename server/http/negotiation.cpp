#include "server/http/negotiation.h"

#include <algorithm>
#include <cctype>

#include "core/base/errors.h"
#include "core/image/image.h"
#include "proto/errors.h"
#include "proto/image_codec.h"

namespace deform::server {

namespace {

/// The first media type of Content-Type, "" when there is none.
std::string contentType(const Request& request) {
  const auto types = mediaTypes(request.header("Content-Type"));
  return types.empty() ? std::string() : types.front();
}

}  // namespace

std::string lowercase(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

std::vector<std::string> mediaTypes(const std::string& header) {
  std::vector<std::string> types;
  std::size_t begin = 0;
  while (begin <= header.size()) {
    const std::size_t end = std::min(header.find(',', begin), header.size());
    std::string type = header.substr(begin, end - begin);
    type = type.substr(0, type.find(';'));
    const auto first = type.find_first_not_of(" \t");
    const auto last = type.find_last_not_of(" \t");
    if (first != std::string::npos)
      types.push_back(lowercase(type.substr(first, last - first + 1)));
    begin = end + 1;
  }
  return types;
}

bool isOctetStream(const Request& request) { return contentType(request) == kOctetStream; }

bool accepts(const Request& request, const std::string& type) {
  const auto types = mediaTypes(request.header("Accept"));
  return std::find(types.begin(), types.end(), type) != types.end();
}

bool acceptsOctetStream(const Request& request) { return accepts(request, kOctetStream); }

proto::Json jsonBody(const Request& request) {
  const std::string type = contentType(request);
  if (!type.empty()) {
    const bool json = type == "application/json" ||
                      (type.size() > 5 && type.compare(type.size() - 5, 5, "+json") == 0);
    if (!json)
      throw proto::ApiError(415, "unsupported_media_type",
                            "expected Content-Type application/json, got " + type);
  }
  return proto::parseJson(request.body);
}

std::optional<PictureUpload> pictureUpload(const Request& request,
                                           const std::vector<std::string>& textKeys) {
  const std::string type = contentType(request);
  if (type.rfind("image/", 0) == 0)
    return PictureUpload{&request.body, proto::parametersObject(request.query, textKeys)};
  if (type != "multipart/form-data") return std::nullopt;
  const FormPart* picture = nullptr;
  int files = 0;
  proto::QueryParams fields;
  for (const FormPart& part : request.parts) {
    if (part.name == "image") picture = &part;
    if (!part.filename.empty()) ++files;
    if (part.filename.empty() && part.name != "image") fields.emplace(part.name, part.content);
  }
  if (!picture && files == 1)
    for (const FormPart& part : request.parts)
      if (!part.filename.empty()) picture = &part;
  if (!picture)
    throw proto::invalidField("/image", "the form needs the picture as a part named \"image\"");
  fields.insert(request.query.begin(), request.query.end());
  return PictureUpload{&picture->content, proto::parametersObject(fields, textKeys)};
}

ImageRgba8 decodePicture(const std::string& bytes, long long maxPixels) {
  try {
    return decodeImage(bytes, static_cast<unsigned long long>(std::max<long long>(1, maxPixels)));
  } catch (const InvalidInput& e) {
    if (e.location() == "pixels")
      throw proto::ApiError(413, "payload_too_large",
                            std::string(e.what()) + " (the server's --max-image-mpx limit)",
                            "/image");
    throw proto::ApiError(422, "invalid_image", e.what(), "/image");
  }
}

}  // namespace deform::server

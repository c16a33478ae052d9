#pragma once
/// /v1/shapes, /v1/sample and /v1/shapes/{id}/image: creating shapes from a
/// mesh or a picture, listing, reading and deleting them.

#include <string>

#include "proto/image_codec.h"
#include "proto/json_text.h"
#include "server/api/context.h"

namespace deform::server {

class ShapesApi {
 public:
  explicit ShapesApi(const ApiContext& context) : context_(context) {}

  /// POST /v1/shapes: a mesh (JSON, OBJ, OFF) or a picture to cut out.
  Response create(const Request& request) const;
  /// GET /v1/shapes (AccessGuard::checkListing).
  Response list(const Request& request) const;
  /// GET /v1/sample
  Response sample(const Request& request) const;
  /// GET /v1/shapes/{id}
  Response get(const Request& request) const;
  /// DELETE /v1/shapes/{id}
  Response remove(const Request& request) const;
  /// GET /v1/shapes/{id}/image: the picture a cut-out was made from, as PNG.
  Response sourceImage(const Request& request) const;
  /// POST /v1/shapes/{id}/remesh: a new shape meshed again from a cut-out's
  /// picture with other parameters, keeping the pins whose points are still
  /// inside. (A session's mesh never changes: the client moves to the new id.)
  Response remesh(const Request& request) const;

 private:
  /// A session from an uploaded picture: decoded, traced, meshed, stored
  /// with the picture's bytes.
  /// @param bytes   the picture as uploaded
  /// @param params  the mesher's parameters (proto::parseCutoutParameters)
  Response createCutout(const std::string& bytes, const proto::Json& params) const;
  /// The answer to a new cut-out session (201): its shape, picture size and parameters.
  Response cutoutCreated(const Session& session, const proto::CutoutRequest& input,
                         double meshMs, proto::Json extra = proto::Json::object()) const;

  const ApiContext& context_;
};

}  // namespace deform::server

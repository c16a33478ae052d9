#pragma once
/// Responses the handlers send: JSON bodies, binary blocks, pictures, and
/// the few fixed shapes (201 with Location, 202 for a job, 204).

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "core/skinning/handles.h"
#include "proto/binary_reply.h"
#include "proto/json_text.h"
#include "server/http.h"

namespace deform::server {

using Clock = std::chrono::steady_clock;

/// Wall time since `start`, in milliseconds.
double millisecondsSince(Clock::time_point start);

/// `body` serialized, with Content-Type application/json.
Response json(int status, const proto::Json& body);
/// A 201 whose Location is `location` ("/v1/shapes/<id>").
Response created(const proto::Json& body, const std::string& location);
/// A 202 for a weights job: its description, Location /v1/jobs/<job>.
Response accepted(const std::string& job, const std::vector<Handle>& handles);
/// An empty 204.
Response noContent();
/// An application/octet-stream reply with its headers.
Response binary(proto::BinaryReply reply);
/// A picture (`contentType` "image/png", "image/gif") with `headers`.
Response picture(const std::string& contentType, const std::vector<std::uint8_t>& bytes,
                 proto::ReplyHeaders headers = {});

}  // namespace deform::server

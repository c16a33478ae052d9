#include "server/http/replies.h"

#include "proto/skinning_codec.h"
#include "server/http/negotiation.h"

namespace deform::server {

double millisecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

Response json(int status, const proto::Json& body) {
  return jsonResponse(status, proto::dumpJson(body));
}

Response created(const proto::Json& body, const std::string& location) {
  Response response = json(201, body);
  response.headers.emplace_back("Location", location);
  return response;
}

Response accepted(const std::string& job, const std::vector<Handle>& handles) {
  Response response = json(202, proto::jobAcceptedResponse(job, handles));
  response.headers.emplace_back("Location", "/v1/jobs/" + job);
  return response;
}

Response noContent() {
  Response response;
  response.status = 204;
  return response;
}

Response binary(proto::BinaryReply reply) {
  Response response;
  response.contentType = kOctetStream;
  response.body = std::move(reply.body);
  response.headers = std::move(reply.headers);
  return response;
}

Response picture(const std::string& contentType, const std::vector<std::uint8_t>& bytes,
                 proto::ReplyHeaders headers) {
  Response response;
  response.contentType = contentType;
  response.body.assign(bytes.begin(), bytes.end());
  response.headers = std::move(headers);
  return response;
}

}  // namespace deform::server

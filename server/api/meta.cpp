#include "server/api/meta.h"

#include "proto/codec.h"
#include "proto/documents.h"
#include "proto/errors.h"
#include "server/http/replies.h"

namespace deform::server {

const char* const kServiceVersion = DEFORM_VERSION;

Response MetaApi::health(const Request&) const {
  return json(200, proto::healthResponse(context_.store.size(), kServiceVersion));
}

Response MetaApi::metrics(const Request&) const {
  Metrics::Gauges gauges;
  gauges.sessions = context_.store.size();
  gauges.residentBytes = residentBytes();
  const JobRegistry::Load load = context_.jobs.load();
  gauges.jobsQueued = load.queued;
  gauges.jobsRunning = load.running;
  gauges.jobsSubmitted = context_.jobs.submitted();
  gauges.evictions = context_.store.evictions();
  gauges.expirations = context_.store.expirations();
  if (const HttpQueueStats* http = context_.httpStats) {
    gauges.httpQueued = http->queued;
    gauges.httpRejected = http->rejected;
  }
  Response response;
  response.contentType = "text/plain; version=0.0.4; charset=utf-8";
  response.body = context_.metrics.render(gauges);
  return response;
}

Response MetaApi::openApi(const Request&) const {
  const auto text = proto::document("openapi.json");
  if (!text) throw proto::notFound("the OpenAPI document is not built in");
  return jsonResponse(200, std::string(*text));
}

Response MetaApi::schema(const Request& request) const {
  std::string name = request.pathParam("name");
  if (name.size() < 5 || name.compare(name.size() - 5, 5, ".json") != 0) name += ".json";
  const auto text = proto::document("schemas/" + name);
  if (!text) throw proto::notFound("no schema named \"" + request.pathParam("name") + "\"");
  return jsonResponse(200, std::string(*text));
}

}  // namespace deform::server

#include "server/app.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>

#include "core/errors.h"
#include "core/mesh.h"
#include "core/pins.h"
#include "core/shapes.h"
#include "proto/binary.h"
#include "proto/codec.h"
#include "proto/documents.h"
#include "proto/errors.h"

namespace deform::server {

const char* const kServiceVersion = DEFORM_VERSION;

namespace {

constexpr const char* kOctetStream = "application/octet-stream";

using Clock = std::chrono::steady_clock;

double millisecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string lowercase(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

/// The media types of a Content-Type or Accept header, without parameters:
/// "application/json; charset=utf-8" → {"application/json"}.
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

bool isOctetStream(const Request& request) {
  const auto types = mediaTypes(request.header("Content-Type"));
  return !types.empty() && types.front() == kOctetStream;
}

bool acceptsOctetStream(const Request& request) {
  for (const auto& type : mediaTypes(request.header("Accept")))
    if (type == kOctetStream) return true;
  return false;
}

/// JSON bodies must say so; a missing Content-Type is taken as JSON.
proto::Json jsonBody(const Request& request) {
  const auto types = mediaTypes(request.header("Content-Type"));
  if (!types.empty()) {
    const std::string& type = types.front();
    const bool json = type == "application/json" ||
                      (type.size() > 5 && type.compare(type.size() - 5, 5, "+json") == 0);
    if (!json)
      throw proto::ApiError(415, "unsupported_media_type",
                            "expected Content-Type application/json, got " + type);
  }
  return proto::parseJson(request.body);
}

Response json(int status, const proto::Json& body) {
  return jsonResponse(status, proto::dumpJson(body));
}

proto::ShapeInfo infoOf(const Session& session) {
  return {session.id(), session.name(), session.mesh(), session.report()};
}

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

Response binaryDeformResponse(const ArapResult& result, proto::Dtype dtype, double totalMs) {
  Response response;
  response.contentType = kOctetStream;
  response.body = proto::encodeVertices(result.vertices, dtype);
  response.headers = {{"X-Vertex-Count", std::to_string(result.vertices.rows())},
                      {"X-Dtype", proto::dtypeName(dtype)},
                      {"X-Iterations", std::to_string(result.iterations)},
                      {"X-Energy", number(proto::finalEnergy(result))},
                      {"X-Converged", result.converged ? "true" : "false"},
                      {"X-Timing-Ms", number(totalMs)},
                      {"X-Solve-Ms", number(result.timing.total)}};
  return response;
}

}  // namespace

App::App(AppOptions options)
    : options_(std::move(options)),
      store_(std::make_unique<SessionStore>(
          SessionStoreOptions{options_.dataDir, options_.flushInterval})),
      web_(options_.webDir) {
  const auto route = [this](const char* method, const char* pattern, auto member) {
    router_.add(method, pattern, [this, member](const Request& r) { return (this->*member)(r); });
  };
  route("GET", "/healthz", &App::health);
  route("GET", "/v1/openapi.json", &App::openApi);
  route("GET", "/v1/schemas/{name}", &App::schema);
  route("POST", "/v1/shapes", &App::createShape);
  route("GET", "/v1/shapes", &App::listShapes);
  route("GET", "/v1/shapes/{id}", &App::getShape);
  route("DELETE", "/v1/shapes/{id}", &App::deleteShape);
  route("PUT", "/v1/shapes/{id}/pins", &App::setPins);
  route("POST", "/v1/shapes/{id}/deform", &App::deform);
  router_.setFallback([this](const Request& r) { return web_.serve(r); });

  if (options_.createSample) ensureSample();
}

void App::ensureSample() {
  for (const auto& session : store_->list())
    if (session->name() == kSampleShapeName) {
      sampleId_ = session->id();
      return;
    }
  // A 400×100 bar in pixel units with 10-pixel cells, placed to show in an
  // 800×600 view (y down).
  Mesh2 bar = makeGrid(41, 11, 200, 250, 600, 350);
  MeshReport report = validateMesh(bar);
  sampleId_ = store_->create(kSampleShapeName, std::move(bar), std::move(report))->id();
}

Response App::health(const Request&) const {
  return json(200, proto::healthResponse(store_->size(), kServiceVersion));
}

Response App::openApi(const Request&) const {
  const auto text = proto::document("openapi.json");
  if (!text) throw proto::notFound("the OpenAPI document is not built in");
  return jsonResponse(200, std::string(*text));
}

Response App::schema(const Request& request) const {
  std::string name = request.pathParam("name");
  if (name.size() < 5 || name.compare(name.size() - 5, 5, ".json") != 0) name += ".json";
  const auto text = proto::document("schemas/" + name);
  if (!text) throw proto::notFound("no schema named \"" + request.pathParam("name") + "\"");
  return jsonResponse(200, std::string(*text));
}

Response App::createShape(const Request& request) {
  proto::CreateShapeRequest input = proto::parseCreateShapeRequest(jsonBody(request));
  if (input.mesh.vertexCount() > options_.limits.maxVertices)
    throw proto::ApiError(413, "payload_too_large",
                          "the mesh has " + std::to_string(input.mesh.vertexCount()) +
                              " vertices; at most " + std::to_string(options_.limits.maxVertices) +
                              " are accepted",
                          input.source == proto::MeshSource::Json  ? "/mesh/vertices"
                          : input.source == proto::MeshSource::Obj ? "/obj"
                                                                   : "/off");
  MeshReport report;
  try {
    report = validateMesh(input.mesh);
  } catch (const InvalidInput& e) {
    throw proto::meshError(e, input.source);
  }
  auto session = store_->create(std::move(input.name), std::move(input.mesh), std::move(report));
  Response response = json(201, proto::createShapeResponse(infoOf(*session)));
  response.headers.emplace_back("Location", "/v1/shapes/" + session->id());
  return response;
}

Response App::listShapes(const Request&) const {
  std::vector<proto::Json> summaries;
  for (const auto& session : store_->list())
    summaries.push_back(proto::shapeSummary(infoOf(*session)));
  return json(200, proto::shapeListResponse(std::move(summaries)));
}

Response App::getShape(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  const Session::State state = session->state();
  return json(200, proto::shapeResponse(infoOf(*session), state.pins, *state.pose));
}

Response App::deleteShape(const Request& request) {
  const std::string id = request.pathParam("id");
  if (!store_->remove(id)) throw proto::notFound("no shape with id \"" + id + "\"");
  Response response;
  response.status = 204;
  return response;
}

Response App::setPins(const Request& request) {
  const auto session = store_->get(request.pathParam("id"));
  const std::vector<PinSpec> specs = proto::parsePinsRequest(jsonBody(request));
  if (specs.size() > static_cast<std::size_t>(options_.limits.maxPins))
    throw proto::ApiError(413, "payload_too_large",
                          "at most " + std::to_string(options_.limits.maxPins) + " pins", "/pins");
  std::vector<int> pins = proto::locatedUnder(
      "/pins", [&] { return resolvePins(session->mesh(), session->report(), specs); });
  const auto deformer = proto::locatedUnder("/pins", [&] { return session->setPins(pins); });
  return json(200, proto::pinsResponse(session->mesh(), pins, deformer.get()));
}

Response App::deform(const Request& request) {
  const Clock::time_point start = Clock::now();
  const auto session = store_->get(request.pathParam("id"));
  const proto::DeformRequest input =
      isOctetStream(request) ? proto::parseBinaryDeformRequest(request.body, request.query)
                             : proto::parseDeformRequest(jsonBody(request));
  const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
  const ArapResult result = session->deform(input.targets, input.options);
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request)) return binaryDeformResponse(result, dtype, totalMs);
  return json(200, proto::deformResponse(result, totalMs));
}

}  // namespace deform::server

#include "server/app.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>

#include "core/base/errors.h"
#include "core/cutout/cgal_mesher.h"
#include "core/cutout/cutout.h"
#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "core/methods/arap_interpolation.h"
#include "core/methods/mls.h"
#include "core/render/heatmap.h"
#include "core/render/raster.h"
#include "core/skinning/bbw.h"
#include "core/skinning/handles.h"
#include "proto/binary.h"
#include "proto/codec.h"
#include "proto/documents.h"
#include "proto/errors.h"
#include "proto/pose_codec.h"
#include "proto/skinning_codec.h"
#include "server/config.h"
#include "server/session_file.h"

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

/// Parameters of a warp that are text even when they look like numbers.
const std::vector<std::string> kWarpTextKeys = {"variant", "background"};

/// The core's locations in an interpolation ("from/3", "triangles/7",
/// "anchorVertex") as request pointers.
std::string interpolationPointer(const std::string& location) {
  if (location.rfind("from", 0) == 0)
    return location.size() > 4 ? "/from/vertices" + location.substr(4) : "/from";
  if (location.rfind("to", 0) == 0)
    return location.size() > 2 ? "/to/vertices" + location.substr(2) : "/to";
  if (location == "anchorVertex") return "/anchor";
  if (location == "t") return "/t";
  return "/from";  // a triangle degenerate in the first pose
}

/// Frames drawn side by side or one after another: every frame in the same
/// box (the frames' common bounding box plus a margin), `frameWidth` wide.
std::vector<ImageRgba8> renderFrames(const Mesh2& mesh, const ImageRgba8* texture,
                                     const std::vector<Eigen::MatrixX2d>& frames, int frameWidth,
                                     std::array<std::uint8_t, 4> background) {
  Eigen::Vector2d low = Eigen::Vector2d::Constant(INFINITY), high = -low;
  for (const Eigen::MatrixX2d& frame : frames)
    for (int t = 0; t < mesh.triangleCount(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector2d p = frame.row(mesh.triangles(t, k)).transpose();
        low = low.cwiseMin(p);
        high = high.cwiseMax(p);
      }
  const double margin = 0.03 * (high - low).maxCoeff();
  // At most 8 times as tall as wide (so the callers can bound the pixels).
  const double tooTall = ((high.y() - low.y()) / 8 - (high.x() - low.x())) / 2;
  if (tooTall > 0) low.x() -= tooTall, high.x() += tooTall;
  RenderOptions options;
  options.viewport =
      Viewport::box(low.x() - margin, low.y() - margin, high.x() + margin, high.y() + margin);
  options.width = frameWidth;
  options.background = background;
  std::vector<ImageRgba8> pictures;
  for (const Eigen::MatrixX2d& frame : frames)
    pictures.push_back(renderTextured(mesh, frame, texture, options));
  return pictures;
}

/// Parameters of a cut-out upload that are text even when they look like numbers.
const std::vector<std::string> kCutoutTextKeys = {"name", "density"};
/// The same for render parameters.
const std::vector<std::string> kRenderTextKeys = {"background", "viewport"};

/// A picture sent as the body (image/*) or as the part "image" of a form
/// (or its only file), with the parameters of the query string and of the
/// form's plain fields (which win).
struct PictureUpload {
  const std::string* bytes;
  proto::Json params;
};

std::optional<PictureUpload> pictureUpload(const Request& request,
                                           const std::vector<std::string>& textKeys);

/// Decodes an uploaded picture: 413 over the limit, 422 invalid_image otherwise.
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

/// Runs `f`, putting the core's locations of a pin method's control points
/// ("rest", "rest/i") and targets under "/targets": the pins are the
/// control points, and the targets are what the request sent for them.
template <class F>
decltype(auto) asPinMethod(const std::string& method, F&& f) {
  try {
    return f();
  } catch (const InvalidInput& e) {
    std::string location = e.location();
    if (location.rfind("rest", 0) == 0) location = "targets" + location.substr(4);
    if (location.rfind("targets", 0) != 0) location = "targets";
    throw proto::invalidGeometry("/" + location,
                                 method + ": " + e.what() + " (the pins are its control points)");
  }
}

Response pngResponse(const std::vector<std::uint8_t>& png) {
  Response response;
  response.contentType = "image/png";
  response.body.assign(png.begin(), png.end());
  return response;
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

Response octetStream(std::string body, std::vector<std::pair<std::string, std::string>> headers) {
  Response response;
  response.contentType = kOctetStream;
  response.body = std::move(body);
  response.headers = std::move(headers);
  return response;
}

Response accepted(const std::string& job, const std::vector<Handle>& handles) {
  Response response = json(202, proto::jobAcceptedResponse(job, handles));
  response.headers.emplace_back("Location", "/v1/jobs/" + job);
  return response;
}

/// The handle index of a heat-map name: "3" of "/weights/3.png".
/// @throws proto::ApiError 404 when it is not a decimal index
std::size_t handleIndexOf(const std::string& text) {
  if (text.empty() || text.size() > 9 || text.find_first_not_of("0123456789") != std::string::npos)
    throw proto::notFound("no heat map named \"" + text + ".png\"; handles are numbered from 0");
  return std::stoul(text);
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

std::optional<PictureUpload> pictureUpload(const Request& request,
                                           const std::vector<std::string>& textKeys) {
  const auto types = mediaTypes(request.header("Content-Type"));
  const std::string type = types.empty() ? std::string() : types.front();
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

}  // namespace

App::App(AppOptions options)
    : options_(std::move(options)),
      store_(std::make_unique<SessionStore>(storeOptions())),
      jobs_(std::make_unique<JobRegistry>(options_.jobs)),
      web_(options_.webDir) {
  const auto route = [this](const char* method, const char* pattern, auto member) {
    router_.add(method, pattern, [this, member](const Request& r) { return (this->*member)(r); });
  };
  route("GET", "/healthz", &App::health);
  route("GET", "/metrics", &App::metrics);
  route("GET", "/v1/openapi.json", &App::openApi);
  route("GET", "/v1/schemas/{name}", &App::schema);
  route("POST", "/v1/shapes", &App::createShape);
  route("GET", "/v1/shapes", &App::listShapes);
  route("GET", "/v1/sample", &App::sampleShape);
  route("GET", "/v1/shapes/{id}", &App::getShape);
  route("DELETE", "/v1/shapes/{id}", &App::deleteShape);
  route("PUT", "/v1/shapes/{id}/pins", &App::setPins);
  route("POST", "/v1/shapes/{id}/deform", &App::deform);
  route("PUT", "/v1/shapes/{id}/handles", &App::setHandles);
  route("GET", "/v1/shapes/{id}/weights", &App::getWeights);
  route("GET", "/v1/shapes/{id}/weights/{j}.png", &App::weightsImage);
  route("GET", "/v1/shapes/{id}/image", &App::sourceImage);
  route("POST", "/v1/shapes/{id}/poses", &App::storePose);
  route("GET", "/v1/shapes/{id}/poses", &App::listPoses);
  route("GET", "/v1/shapes/{id}/poses/{name}", &App::getPose);
  route("DELETE", "/v1/shapes/{id}/poses/{name}", &App::deletePose);
  route("POST", "/v1/shapes/{id}/interpolate", &App::interpolate);
  route("POST", "/v1/warp", &App::warp);
  route("POST", "/v1/shapes/{id}/render", &App::render);
  route("GET", "/v1/shapes/{id}/render.png", &App::renderCurrent);
  route("GET", "/v1/jobs/{id}", &App::getJob);
  router_.setFallback([this](const Request& r) { return web_.serve(r); });
  router_.setMiddleware([this](const Request& r, const Handler& next) { return guard(r, next); });

  if (options_.createSample) ensureSample();
  resumeWeights();
}

App::~App() {
  stopping_ = true;
  jobs_.reset();
}

namespace {

/// "Host: example.com:8080" → "example.com"; "[::1]:8080" → "[::1]".
std::string hostName(const std::string& host) {
  if (!host.empty() && host.front() == '[') {
    const std::size_t close = host.find(']');
    return close == std::string::npos ? host : host.substr(0, close + 1);
  }
  return host.substr(0, host.find(':'));
}

/// "https://app.example.com:8443" → "app.example.com:8443".
std::string authorityOf(const std::string& origin) {
  const std::size_t scheme = origin.find("://");
  return lowercase(scheme == std::string::npos ? origin : origin.substr(scheme + 3));
}

}  // namespace

bool App::hostAllowed(const Request& request) const {
  const std::string host = request.header("Host");
  if (host.empty()) return true;  // HTTP/1.0: no name a page could have used
  const std::string name = lowercase(hostName(host));
  if (!options_.allowedHosts.empty())
    return std::any_of(options_.allowedHosts.begin(), options_.allowedHosts.end(),
                       [&](const std::string& allowed) {
                         return allowed == "*" || lowercase(allowed) == name;
                       });
  return !options_.loopbackOnly || isLoopbackHost(name);
}

bool App::forwardedFromElsewhere(const Request& request) {
  // The proxy's own entry is the last: what came before it, the client may
  // have written itself.
  std::string client;
  const std::string forwardedFor = request.header("X-Forwarded-For");
  if (!forwardedFor.empty()) client = forwardedFor.substr(forwardedFor.rfind(',') + 1);
  const std::string forwarded = lowercase(request.header("Forwarded"));
  if (client.empty() && !forwarded.empty()) {
    const std::size_t at = forwarded.rfind("for=");
    if (at == std::string::npos) return true;
    client = forwarded.substr(at + 4, forwarded.find_first_of(";,", at) - at - 4);
    client.erase(std::remove(client.begin(), client.end(), '"'), client.end());
    if (client.rfind('[', 0) == 0) client = hostName(client);
    else client = client.substr(0, client.find(':'));
  }
  if (client.empty()) return !forwarded.empty();
  client.erase(0, client.find_first_not_of(' '));
  client.erase(client.find_last_not_of(' ') + 1);
  return !isLoopbackHost(client);
}

Response App::guard(const Request& request, const Handler& next) const {
  const std::string origin = request.header("Origin");
  const bool allowedOrigin =
      !origin.empty() && std::any_of(options_.corsOrigins.begin(), options_.corsOrigins.end(),
                                     [&](const std::string& o) { return o == "*" || o == origin; });
  if (request.path != "/healthz" && !hostAllowed(request))
    return jsonResponse(
        403, proto::dumpJson(proto::errorBody(
                 "forbidden", "this server does not answer to the host \"" +
                                  hostName(request.header("Host")) +
                                  "\" (--allowed-hosts; by default only loopback names on a "
                                  "loopback address)")));
  // A state-changing request from another site's page: a browser sends
  // "simple" POSTs (no Content-Type, a form) without asking first, so CORS
  // alone does not stop them. Pages of the server itself, and of the
  // --cors-origins, may.
  const bool changes = request.method != "GET" && request.method != "HEAD" &&
                       request.method != "OPTIONS";
  if (changes && !origin.empty() && !allowedOrigin &&
      authorityOf(origin) != lowercase(request.header("Host")))
    return jsonResponse(
        403, proto::dumpJson(proto::errorBody(
                 "forbidden", "a page on \"" + origin +
                                  "\" may not change this server's shapes (--cors-origins)")));
  const auto withCors = [&](Response response) {
    if (!allowedOrigin) return response;
    response.headers.emplace_back("Access-Control-Allow-Origin", origin);
    response.headers.emplace_back("Vary", "Origin");
    response.headers.emplace_back("Access-Control-Expose-Headers",
                                  "Location, X-Vertex-Count, X-Dtype, X-Iterations, X-Energy, "
                                  "X-Converged, X-Timing-Ms, X-Solve-Ms, X-Precompute-Ms, "
                                  "X-Frame-Count, X-T, X-Render-Ms, X-Warp-Ms");
    return response;
  };
  // A browser's preflight: answered here, before authorization (it carries
  // no credentials by design).
  if (request.method == "OPTIONS" && !request.header("Access-Control-Request-Method").empty()) {
    Response response;
    response.status = allowedOrigin ? 204 : 403;
    if (!allowedOrigin)
      return jsonResponse(403, proto::dumpJson(proto::errorBody(
                                   "forbidden", "the origin \"" + origin +
                                                    "\" may not call this API (--cors-origins)")));
    response.headers = {{"Access-Control-Allow-Methods", "GET, POST, PUT, DELETE"},
                        {"Access-Control-Allow-Headers", "Authorization, Content-Type, Accept"},
                        {"Access-Control-Max-Age", "600"}};
    return withCors(std::move(response));
  }
  if (!options_.apiKey.empty() &&
      (request.path.rfind("/v1/", 0) == 0 || request.path == "/metrics")) {
    const std::string expected = "Bearer " + options_.apiKey;
    const std::string given = request.header("Authorization");
    // Compared in time independent of where they differ.
    unsigned char difference = given.size() == expected.size() ? 0 : 1;
    for (std::size_t i = 0; i < given.size() && i < expected.size(); ++i)
      difference |= static_cast<unsigned char>(given[i] ^ expected[i]);
    if (difference != 0) {
      Response response = jsonResponse(
          401, proto::dumpJson(proto::errorBody(
                   "unauthorized", given.empty() ? "this server needs an API key: send "
                                                   "Authorization: Bearer <key>"
                                                 : "the API key is not valid")));
      response.headers.emplace_back("WWW-Authenticate", "Bearer");
      return withCors(std::move(response));
    }
  }
  const Clock::time_point start = Clock::now();
  Response response = next(request);
  metrics_.observeRequest(response.route, request.method, response.status,
                          millisecondsSince(start) / 1000);
  // What a request builds is dropped from others once memory is over budget.
  if (request.method != "GET" && request.method != "HEAD") store_->trimToBudget();
  return withCors(std::move(response));
}

Response App::metrics(const Request&) const {
  Metrics::Gauges gauges;
  gauges.sessions = store_->size();
  gauges.residentBytes = residentBytes();
  const JobRegistry::Load load = jobs_->load();
  gauges.jobsQueued = load.queued;
  gauges.jobsRunning = load.running;
  gauges.jobsSubmitted = jobs_->submitted();
  gauges.evictions = store_->evictions();
  gauges.expirations = store_->expirations();
  if (httpStats_) {
    gauges.httpQueued = httpStats_->queued;
    gauges.httpRejected = httpStats_->rejected;
  }
  Response response;
  response.contentType = "text/plain; version=0.0.4; charset=utf-8";
  response.body = metrics_.render(gauges);
  return response;
}

SessionStoreOptions App::storeOptions() {
  SessionStoreOptions store;
  store.dataDir = options_.dataDir;
  store.flushInterval = options_.flushInterval;
  store.memoryBudgetBytes = options_.memoryBudgetBytes;
  store.idleExpiry = options_.idleExpiry;
  store.writeFile = options_.writeFile;
  return store;
}

void App::resumeWeights() {
  for (const auto& session : store_->list()) resumeWeights(session);
}

std::shared_ptr<const Skinning> App::weightsOf(Session& session) const {
  resumeWeights(session.shared_from_this());
  return session.skinning();
}

void App::resumeWeights(const std::shared_ptr<Session>& session) const {
  Session::State state = session->state();
  if (state.handles.empty() || state.skinning || !state.weightsJob.empty()) return;
  try {
    session->setWeightsJob(
        state.handlesGeneration,
        startWeightsJob(session, std::move(state.handles), state.handlesGeneration));
  } catch (const std::exception& e) {
    // The queue is full: the next change of handles, or restart, tries again.
    spdlog::warn("session {}: cannot restart its weights: {}", session->id(), e.what());
  }
}

void App::ensureSample() {
  for (const auto& session : store_->list())
    if (session->name() == kSampleShapeName) {
      sampleId_ = session->id();
      session->setKeep(true);
      return;
    }
  // A 400×100 bar in pixel units with 10-pixel cells, placed to show in an
  // 800×600 view (y down).
  Mesh2 bar = makeGrid(41, 11, 200, 250, 600, 350);
  MeshReport report = validateMesh(bar);
  const auto sample = store_->create(kSampleShapeName, std::move(bar), std::move(report));
  sample->setKeep(true);
  sampleId_ = sample->id();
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
  if (const auto upload = pictureUpload(request, kCutoutTextKeys))
    return createCutout(*upload->bytes, upload->params);
  MeshTextLimits limits;
  limits.maxVertices = options_.limits.maxVertices;
  limits.maxTriangles = options_.limits.maxTriangles;
  proto::CreateShapeRequest input = proto::parseCreateShapeRequest(jsonBody(request), limits);
  if (input.mesh.vertexCount() > options_.limits.maxVertices)
    throw proto::ApiError(413, "payload_too_large",
                          "the mesh has " + std::to_string(input.mesh.vertexCount()) +
                              " vertices; at most " + std::to_string(options_.limits.maxVertices) +
                              " are accepted",
                          input.source == proto::MeshSource::Json  ? "/mesh/vertices"
                          : input.source == proto::MeshSource::Obj ? "/obj"
                                                                   : "/off");
  if (input.mesh.triangleCount() > options_.limits.maxTriangles)
    throw proto::ApiError(413, "payload_too_large",
                          "the mesh has " + std::to_string(input.mesh.triangleCount()) +
                              " triangles; at most " +
                              std::to_string(options_.limits.maxTriangles) + " are accepted",
                          input.source == proto::MeshSource::Json  ? "/mesh/triangles"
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

Response App::listShapes(const Request& request) const {
  if (!options_.listShapes)
    throw proto::ApiError(403, "forbidden",
                          "this server does not list shapes: their ids are their only key "
                          "(start it with an API key, or --list-shapes on)");
  if (options_.listShapesLocalOnly && forwardedFromElsewhere(request))
    throw proto::ApiError(403, "forbidden",
                          "this server lists shapes to its own machine only, and this request "
                          "came through a proxy: their ids are their only key (start it with "
                          "an API key, or --list-shapes on)");
  std::vector<proto::Json> summaries;
  for (const auto& session : store_->list())
    summaries.push_back(proto::shapeSummary(infoOf(*session)));
  return json(200, proto::shapeListResponse(std::move(summaries)));
}

Response App::sampleShape(const Request&) const {
  const auto session = sampleId_.empty() ? nullptr : store_->find(sampleId_);
  if (!session) throw proto::notFound("this server has no sample shape");
  const Session::State state = session->state();
  return json(200, proto::shapeResponse(infoOf(*session), state.pins, *state.pose));
}

Response App::getShape(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  const Session::State state = session->state();
  proto::Json body = proto::shapeResponse(infoOf(*session), state.pins, *state.pose);
  if (const auto& image = session->image())
    body["image"] = {{"width", image->width}, {"height", image->height}};
  if (!state.handles.empty())
    proto::addHandles(body, state.handles, state.skinning ? &state.skinning->report : nullptr,
                      state.weightsJob);
  return json(200, body);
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
  Session::Change change = session->beginChange();
  const auto deformer = proto::locatedUnder("/pins", [&] { return session->setPins(pins); });
  if (deformer) metrics_.observePrecompute("arap", deformer->precomputeMs() / 1000);
  store_->commit(change);
  return json(200, proto::pinsResponse(session->mesh(), pins, deformer.get()));
}

Response App::deform(const Request& request) {
  const Clock::time_point start = Clock::now();
  const auto session = store_->get(request.pathParam("id"));
  const proto::DeformRequest input =
      isOctetStream(request) ? proto::parseBinaryDeformRequest(request.body, request.query)
                             : proto::parseDeformRequest(jsonBody(request));
  if (input.method == "lbs") return deformLbs(request, *session, input.transforms, start);
  const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
  if (input.method != "arap") {
    const PinMethodParameters parameters{input.alpha, input.regularization};
    const bool dense = input.method.rfind("mls-", 0) == 0 || input.method == "tps";
    const std::int64_t entries = std::int64_t{session->mesh().vertexCount()} *
                                 (static_cast<std::int64_t>(input.targets.rows()) + 3);
    if (dense && entries > options_.limits.maxDenseEntries)
      throw proto::ApiError(413, "payload_too_large",
                            input.method + " keeps a dense table of vertices × pins: " +
                                std::to_string(entries) + " entries, over the server's limit of " +
                                std::to_string(options_.limits.maxDenseEntries) +
                                "; use fewer pins, or arap / arap-two-step",
                            "/targets");
    const Session::MethodResult result = asPinMethod(input.method, [&] {
      return session->deformWith(
          pinMethodKey(input.method, parameters),
          [&](const Mesh2& mesh, const std::vector<int>& pins) {
            return makePinMethod(input.method, parameters, mesh, pins);
          },
          input.targets);
    });
    if (result.precomputeMs > 0)
      metrics_.observePrecompute(input.method, result.precomputeMs / 1000);
    const double totalMs = millisecondsSince(start);
    if (acceptsOctetStream(request))
      return octetStream(proto::encodeVertices(result.vertices, dtype),
                         {{"X-Vertex-Count", std::to_string(result.vertices.rows())},
                          {"X-Dtype", proto::dtypeName(dtype)},
                          {"X-Timing-Ms", number(totalMs)},
                          {"X-Solve-Ms", number(result.solveMs)},
                          {"X-Precompute-Ms", number(result.precomputeMs)}});
    return json(200, proto::pinMethodDeformResponse(input.method, result.vertices,
                                                    result.precomputeMs, result.solveMs, totalMs));
  }
  const ArapResult result = session->deform(input.targets, input.options);
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request)) return binaryDeformResponse(result, dtype, totalMs);
  return json(200, proto::deformResponse(result, totalMs));
}

Response App::deformLbs(const Request& request, Session& session,
                        const std::vector<proto::TransformSpec>& transforms,
                        Clock::time_point start) {
  const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
  const auto skinning = weightsOf(session);
  const std::vector<Affine2> affine = proto::handleTransforms(transforms, skinning->handles);
  const Clock::time_point blendStart = Clock::now();
  const auto pose = std::make_shared<const Eigen::MatrixX2d>(
      proto::locatedUnder("", [&] { return skinning->blend.deform(affine); }));
  const double blendMs = millisecondsSince(blendStart);
  session.setPose(pose);
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request))
    return octetStream(proto::encodeVertices(*pose, dtype),
                       {{"X-Vertex-Count", std::to_string(pose->rows())},
                        {"X-Dtype", proto::dtypeName(dtype)},
                        {"X-Timing-Ms", number(totalMs)},
                        {"X-Solve-Ms", number(blendMs)}});
  return json(200, proto::lbsDeformResponse(*pose, blendMs, totalMs));
}

Response App::setHandles(const Request& request) {
  const auto session = store_->get(request.pathParam("id"));
  const std::vector<HandleSpec> specs = proto::parseHandlesRequest(jsonBody(request));
  const std::int64_t entries =
      std::int64_t{session->mesh().vertexCount()} * static_cast<std::int64_t>(specs.size());
  if (entries > options_.limits.maxWeightEntries)
    throw proto::ApiError(
        413, "payload_too_large",
        std::to_string(specs.size()) + " handles on " +
            std::to_string(session->mesh().vertexCount()) + " vertices need " +
            std::to_string(entries) + " weights, over the server's limit of " +
            std::to_string(options_.limits.maxWeightEntries) + " (vertices × handles)",
        "/handles");
  std::vector<Handle> handles = proto::locatedUnder(
      "/handles", [&] { return resolveHandles(session->mesh(), session->report(), specs); });
  // A set that will need a job is refused while the job queue is full,
  // before it replaces the session's handles.
  const std::int64_t jobWork =
      std::int64_t{session->mesh().vertexCount()} * static_cast<std::int64_t>(handles.size());
  if (!handles.empty() && jobWork > options_.backgroundWeightsWork) {
    const JobRegistry::Load load = jobs_->load();
    if (load.queued + load.running >= static_cast<std::size_t>(options_.limits.maxJobs)) {
      Response busy = errorResponse(std::make_exception_ptr(proto::ApiError(
          429, "too_many_jobs",
          std::to_string(load.queued + load.running) +
              " weight computations are queued or running, the server's limit; retry later")));
      busy.headers.emplace_back("Retry-After", "5");
      return busy;
    }
  }
  Session::Change stored = session->beginChange();
  const Session::HandlesChange change = session->setHandles(handles);
  store_->commit(stored);
  if (change.skinning)
    return json(200, proto::handlesResponse(change.skinning->handles, change.skinning->report));
  if (!change.job.empty()) return accepted(change.job, handles);
  if (handles.empty()) return json(200, proto::handlesResponse({}, {}));

  const std::int64_t work =
      std::int64_t{session->mesh().vertexCount()} * static_cast<std::int64_t>(handles.size());
  if (work <= options_.backgroundWeightsWork)
    return json(200, computeWeights(session, std::move(handles), change.generation, {}));
  const std::string job = startWeightsJob(session, handles, change.generation);
  session->setWeightsJob(change.generation, job);
  return accepted(job, handles);
}

proto::Json App::computeWeights(const std::shared_ptr<Session>& session,
                                std::vector<Handle> handles, std::uint64_t generation,
                                const JobRegistry::Progress& progress) const {
  const auto superseded = [] {
    return proto::ApiError(409, "superseded",
                           "a newer handle set replaced this one before its weights were ready");
  };
  // A queued job whose handle set was replaced has nothing left to do.
  if (!session->handlesCurrent(generation)) throw superseded();
  const auto deleted = [&] { return !store_->holds(session); };
  // Stop early once the result could no longer be used.
  const auto cancelled = [&] {
    return stopping_ || !session->handlesCurrent(generation) || deleted();
  };
  std::shared_ptr<const Skinning> skinning;
  try {
    skinning = computeSkinning(session->mesh(), std::move(handles), cancelled, progress);
  } catch (const Cancelled&) {
    if (stopping_)
      throw proto::ApiError(503, "shutting_down",
                            "the server stopped before the weights were ready; it computes "
                            "them again when it starts");
    if (deleted())
      throw proto::notFound("the shape " + session->id() +
                            " was deleted while its weights were computed");
    throw superseded();
  } catch (...) {
    session->failWeights(generation);
    throw;
  }
  if (deleted())
    throw proto::notFound("the shape " + session->id() +
                          " was deleted while its weights were computed");
  if (!session->finishWeights(generation, skinning)) throw superseded();
  metrics_.observePrecompute("weights", skinning->report.milliseconds / 1000);
  try {
    store_->persist(*session);
  } catch (const StorageError& e) {
    // The weights can be computed again; the flusher retries the write.
    spdlog::warn("session {}: its weights could not be stored yet: {}", session->id(), e.what());
  }
  return proto::handlesResponse(skinning->handles, skinning->report);
}

std::string App::startWeightsJob(const std::shared_ptr<Session>& session,
                                 std::vector<Handle> handles, std::uint64_t generation) const {
  const std::int64_t cost =
      std::int64_t{session->mesh().vertexCount()} * static_cast<std::int64_t>(handles.size());
  return jobs_->submit([this, session, handles = std::move(handles),
                        generation](const JobRegistry::Progress& progress) {
    return computeWeights(session, handles, generation, progress);
  }, session->id(), cost);
}

Response App::getJob(const Request& request) const {
  const std::string id = request.pathParam("id");
  const auto job = jobs_->find(id);
  if (!job) throw proto::notFound("no job with id \"" + id + "\"");
  return json(200,
              proto::jobResponse(job->id, job->status, job->progress,
                                 job->status == proto::JobStatus::Done ? &job->result : nullptr,
                                 job->status == proto::JobStatus::Failed ? &job->error : nullptr));
}

Response App::getWeights(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
  const auto skinning = weightsOf(*session);
  if (!acceptsOctetStream(request)) return json(200, proto::weightsResponse(skinning->weights));
  return octetStream(proto::encodeMatrix(skinning->weights, dtype),
                     {{"X-Vertex-Count", std::to_string(skinning->weights.rows())},
                      {"X-Handle-Count", std::to_string(skinning->weights.cols())},
                      {"X-Dtype", proto::dtypeName(dtype)}});
}

Response App::weightsImage(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  const std::size_t j = handleIndexOf(request.pathParam("j"));
  HeatmapOptions options = proto::parseHeatmapOptions(
      request.queryParam("width"), request.queryParam("wireframe"), request.queryParam("y_up"));
  const auto skinning = weightsOf(*session);
  if (j >= skinning->handles.size())
    throw proto::notFound("no handle " + std::to_string(j) + "; the shape has " +
                          std::to_string(skinning->handles.size()));
  // A point handle is marked at its vertex, a bone by its segment and ends.
  const Handle& handle = skinning->handles[j];
  if (handle.type == HandleType::Bone) options.segments.emplace_back(handle.restFrom, handle.restTo);
  options.markers.push_back(handle.restFrom);
  if (handle.type == HandleType::Bone) options.markers.push_back(handle.restTo);
  return pngResponse(encodePng(renderHeatmap(
      session->mesh(), skinning->weights.col(static_cast<Eigen::Index>(j)), options)));
}

Response App::createCutout(const std::string& bytes, const proto::Json& params) {
  proto::CutoutRequest input = proto::parseCutoutParameters(params);
  const Clock::time_point start = Clock::now();
  ImageRgba8 image = decodePicture(bytes, options_.limits.maxImagePixels);
  std::vector<Polygon> polygons;
  try {
    polygons = traceOutlines(image, input.cutout);
  } catch (const InvalidInput& e) {
    throw proto::ApiError(422, "invalid_image",
                          std::string(e.what()) + "; lower alpha_threshold or color_tolerance",
                          "/image");
  }
  MeshingOptions meshing = input.meshing;
  meshing.maxVertices = std::max(3, options_.limits.maxVertices);
  Mesh2 mesh;
  try {
    mesh = meshPolygons(polygons, meshing);
  } catch (const NumericalFailure& e) {
    throw proto::ApiError(422, "numerical_failure",
                          std::string("the picture could not be meshed: ") + e.what() +
                              " (at most " + std::to_string(meshing.maxVertices) +
                              " vertices; a larger max_area or a coarser density needs fewer)",
                          "/max_area");
  }
  MeshReport report = proto::locatedUnder("/image", [&] { return validateMesh(mesh); });
  const double meshMs = millisecondsSince(start);
  const auto picture = std::make_shared<const ImageRgba8>(std::move(image));
  auto session = store_->create(input.name, std::move(mesh), std::move(report), picture, bytes);
  proto::Json body = proto::createShapeResponse(infoOf(*session));
  body["image"] = {{"width", picture->width}, {"height", picture->height}};
  body["cutout"] = proto::cutoutParametersJson(input);
  body["cutout"]["milliseconds"] = meshMs;
  Response response = json(201, body);
  response.headers.emplace_back("Location", "/v1/shapes/" + session->id());
  return response;
}

Response App::sourceImage(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  if (!session->image())
    throw proto::notFound("the shape " + session->id() +
                          " was made from a mesh and has no picture");
  return pngResponse(encodePng(*session->image(), kFastPng));
}

Response App::storePose(const Request& request) {
  const auto session = store_->get(request.pathParam("id"));
  proto::StorePoseRequest input = proto::parseStorePoseRequest(jsonBody(request));
  std::shared_ptr<const Eigen::MatrixX2d> pose;
  if (input.vertices) {
    if (input.vertices->rows() != session->mesh().vertexCount())
      throw proto::invalidGeometry("/vertices",
                                   "expected " + std::to_string(session->mesh().vertexCount()) +
                                       " vertices, got " + std::to_string(input.vertices->rows()));
    pose = std::make_shared<const Eigen::MatrixX2d>(std::move(*input.vertices));
  } else {
    pose = session->state().pose;
  }
  const std::int64_t stored = std::int64_t{session->mesh().vertexCount()} *
                              static_cast<std::int64_t>(session->poseNames().size() + 1);
  if (stored > options_.limits.maxPoseVertices && !session->pose(input.name))
    throw proto::ApiError(409, "too_many_poses",
                          "the shape's stored poses would hold " + std::to_string(stored) +
                              " vertices, over the server's limit of " +
                              std::to_string(options_.limits.maxPoseVertices) +
                              "; delete one first",
                          "/name");
  Session::Change change = session->beginChange();
  const bool replaced = session->storePose(input.name, pose);
  store_->commit(change);
  Response response = json(replaced ? 200 : 201, proto::poseResponse(input.name, *pose));
  response.headers.emplace_back("Location", "/v1/shapes/" + session->id() + "/poses/" + input.name);
  return response;
}

Response App::listPoses(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  return json(200, proto::poseListResponse(session->poseNames()));
}

Response App::getPose(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  const std::string name = request.pathParam("name");
  const auto pose = session->pose(name);
  if (!pose) throw proto::notFound("the shape has no pose named \"" + name + "\"");
  return json(200, proto::poseResponse(name, *pose));
}

Response App::deletePose(const Request& request) {
  const auto session = store_->get(request.pathParam("id"));
  const std::string name = request.pathParam("name");
  Session::Change change = session->beginChange();
  if (!session->removePose(name))
    throw proto::notFound("the shape has no pose named \"" + name + "\"");
  store_->commit(change);
  Response response;
  response.status = 204;
  return response;
}

Response App::interpolate(const Request& request) const {
  const Clock::time_point start = Clock::now();
  const auto session = store_->get(request.pathParam("id"));
  const proto::InterpolateRequest input =
      proto::parseInterpolateRequest(jsonBody(request), options_.limits.interpolation);
  const Mesh2& mesh = session->mesh();
  const Session::State state = session->state();
  const auto resolve = [&](const proto::PoseRef& ref, const std::string& pointer) {
    switch (ref.kind) {
      case proto::PoseRef::Kind::Rest:
        return mesh.vertices;
      case proto::PoseRef::Kind::Current:
        return Eigen::MatrixX2d(*state.pose);
      case proto::PoseRef::Kind::Stored: {
        const auto it = state.poses.find(ref.name);
        if (it == state.poses.end()) {
          std::string names;
          for (const auto& entry : state.poses) names += (names.empty() ? "" : ", ") + entry.first;
          throw proto::invalidGeometry(
              pointer + "/pose", "the shape has no pose named \"" + ref.name + "\" (stored: " +
                                     (names.empty() ? std::string("none") : names) + ")");
        }
        return Eigen::MatrixX2d(*it->second);
      }
      case proto::PoseRef::Kind::Vertices:
        if (ref.vertices.rows() != mesh.vertexCount())
          throw proto::invalidGeometry(pointer + "/vertices",
                                       "expected " + std::to_string(mesh.vertexCount()) +
                                           " vertices, got " + std::to_string(ref.vertices.rows()));
        return ref.vertices;
    }
    return mesh.vertices;
  };
  const Eigen::MatrixX2d from = resolve(input.from, "/from"), to = resolve(input.to, "/to");
  if (input.anchor && *input.anchor >= mesh.vertexCount())
    throw proto::invalidGeometry("/anchor", "vertex " + std::to_string(*input.anchor) +
                                                " is out of range; the shape has " +
                                                std::to_string(mesh.vertexCount()));

  const auto tooLarge = [](const std::string& what, std::int64_t size, std::int64_t limit) {
    return proto::ApiError(413, "payload_too_large",
                           what + " would be " + std::to_string(size) +
                               ", over the server's limit of " + std::to_string(limit) +
                               "; ask for fewer frames",
                           "/t");
  };
  const auto accepts = [&](const char* type) {
    for (const auto& t : mediaTypes(request.header("Accept")))
      if (t == type) return true;
    return false;
  };
  const std::int64_t frameVertices = static_cast<std::int64_t>(input.t.size()) * mesh.vertexCount();
  if (frameVertices > options_.limits.maxFrameVertices)
    throw tooLarge("frames × vertices", frameVertices, options_.limits.maxFrameVertices);
  // A JSON vertex costs about 40 bytes of text and a few times that while
  // the answer is built: 1,000 frames of 19,881 vertices made a 772 MB
  // answer and took 3.2 GB. Binary frames are 8 or 16 bytes a vertex.
  const bool asJson = !accepts("image/png") && !accepts("image/gif") && !acceptsOctetStream(request);
  if (asJson && frameVertices > options_.limits.maxJsonFrameVertices)
    throw proto::ApiError(413, "payload_too_large",
                          "frames × vertices as JSON would be " + std::to_string(frameVertices) +
                              ", over the server's limit of " +
                              std::to_string(options_.limits.maxJsonFrameVertices) +
                              "; ask for binary frames (Accept: application/octet-stream) or "
                              "fewer frames",
                          "/t");
  std::vector<Eigen::MatrixX2d> frames;
  double precomputeMs = 0;
  Clock::time_point framesStart;
  try {
    if (input.method == "arap") {
      ArapInterpolationOptions options;
      if (input.anchor) {
        options.anchor = ArapInterpolationOptions::Anchor::Vertex;
        options.anchorVertex = *input.anchor;
      }
      const Clock::time_point precomputeStart = Clock::now();
      bool built = false;
      const auto interpolator = session->interpolator(
          from, to, options,
          [&] { return std::make_shared<const ArapInterpolator>(mesh, from, to, options); }, built);
      precomputeMs = built ? millisecondsSince(precomputeStart) : 0.0;
      if (built) metrics_.observePrecompute("interpolation", precomputeMs / 1000);
      framesStart = Clock::now();
      for (double t : input.t) frames.push_back(interpolator->frame(t));
    } else {
      framesStart = Clock::now();
      for (double t : input.t) frames.push_back(linearBlend(from, to, t));
    }
  } catch (const InvalidInput& e) {
    throw proto::invalidGeometry(interpolationPointer(e.location()), e.what());
  }
  const double framesMs = millisecondsSince(framesStart);
  // Poses near the largest double overflow the frames' solve or blend.
  for (const Eigen::MatrixX2d& frame : frames)
    if (!frame.allFinite())
      throw proto::invalidGeometry(
          "/to", "a frame overflows (a coordinate is not finite): the poses are too far apart");

  if (accepts("image/png") || accepts("image/gif")) {
    const bool gif = accepts("image/gif") && !accepts("image/png");
    // The frames' height is not known before they are framed: bound it by
    // the widest aspect ratio a frame can have (a box 8 times as tall).
    const std::int64_t framePixels =
        static_cast<std::int64_t>(input.t.size()) * input.frameWidth * input.frameWidth * 8;
    if (framePixels > options_.limits.maxFramePixels)
      throw tooLarge("frames × pixels (at most)", framePixels, options_.limits.maxFramePixels);
    if (input.t.size() * static_cast<std::size_t>(input.frameWidth) > 16384 && !gif)
      throw proto::invalidField("/frame_width",
                                "a strip is at most 16,384 pixels wide; use fewer "
                                "frames or a smaller frame_width");
    // A GIF keeps no transparency: its frames get a white background.
    const std::array<std::uint8_t, 4> background =
        gif ? std::array<std::uint8_t, 4>{255, 255, 255, 255}
            : std::array<std::uint8_t, 4>{0, 0, 0, 0};
    const std::vector<ImageRgba8> pictures = proto::locatedUnder("", [&] {
      return renderFrames(mesh, session->image().get(), frames, input.frameWidth, background);
    });
    Response response;
    if (gif) {
      const std::vector<std::uint8_t> bytes = encodeGif(pictures, input.fps);
      response.contentType = "image/gif";
      response.body.assign(bytes.begin(), bytes.end());
    } else {
      ImageRgba8 strip;
      strip.width = pictures.front().width * static_cast<int>(pictures.size());
      strip.height = pictures.front().height;
      strip.pixels.resize(std::size_t(strip.width) * strip.height * 4);
      const std::size_t row = std::size_t(pictures.front().width) * 4;
      for (std::size_t f = 0; f < pictures.size(); ++f)
        for (int y = 0; y < strip.height; ++y)
          std::copy_n(&pictures[f].pixels[y * row], row,
                      &strip.pixels[(std::size_t(y) * strip.width) * 4 + f * row]);
      response = pngResponse(encodePng(strip, kFastPng));
    }
    response.headers = {{"X-Frame-Count", std::to_string(frames.size())},
                        {"X-Timing-Ms", number(millisecondsSince(start))}};
    return response;
  }
  if (acceptsOctetStream(request)) {
    const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
    std::string body, times;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      body += proto::encodeVertices(frames[f], dtype);
      times += (f ? "," : "") + number(input.t[f]);
    }
    return octetStream(std::move(body), {{"X-Frame-Count", std::to_string(frames.size())},
                                         {"X-Vertex-Count", std::to_string(mesh.vertexCount())},
                                         {"X-Dtype", proto::dtypeName(dtype)},
                                         {"X-T", times},
                                         {"X-Timing-Ms", number(millisecondsSince(start))}});
  }
  return json(200, proto::interpolateResponse(input.method, input.t, frames, precomputeMs, framesMs,
                                              millisecondsSince(start)));
}

Response App::warp(const Request& request) const {
  const Clock::time_point start = Clock::now();
  const auto upload = pictureUpload(request, kWarpTextKeys);
  if (!upload)
    throw proto::ApiError(415, "unsupported_media_type",
                          "send the picture as the body (Content-Type image/png, or another "
                          "image type) or as the part \"image\" of a multipart/form-data body");
  const proto::WarpRequest input = proto::parseWarpParameters(upload->params);
  const auto points = static_cast<std::int64_t>(input.rest.rows());
  if (points > options_.limits.maxWarpPoints)
    throw proto::ApiError(413, "payload_too_large",
                          std::to_string(points) + " control points; at most " +
                              std::to_string(options_.limits.maxWarpPoints) + " are accepted",
                          "/rest");
  const ImageRgba8 image = decodePicture(*upload->bytes, options_.limits.maxImagePixels);
  // Each grid node weighs every control point: bound the product before
  // the warp starts (a 64-megapixel picture at cell 1 with 200 points took
  // 80 s and 2.6 GB).
  const std::int64_t cell = std::max(1, input.options.cellSize);
  const std::int64_t nodes = (image.width / cell + 2) * (image.height / cell + 2);
  if (nodes * points > options_.limits.maxWarpWork)
    throw proto::ApiError(
        413, "payload_too_large",
        "the warp would weigh " + std::to_string(points) + " control points at " +
            std::to_string(nodes) + " grid nodes, over the server's limit of " +
            std::to_string(options_.limits.maxWarpWork) +
            " (grid nodes × points): use a larger cell_size or fewer points",
        "/cell_size");
  ImageRgba8 warped;
  try {
    warped = warpImage(image, input.rest, input.targets, input.options);
  } catch (const InvalidInput& e) {
    const std::string& location = e.location();
    const std::string pointer = location == "cellSize" ? "/cell_size"
                                : location.empty()     ? "/rest"
                                                       : "/" + location;
    throw proto::invalidGeometry(pointer, e.what());
  }
  const double warpMs = millisecondsSince(start);
  Response response = pngResponse(encodePng(warped, kFastPng));
  response.headers = {{"X-Warp-Ms", number(warpMs)},
                      {"X-Timing-Ms", number(millisecondsSince(start))}};
  return response;
}

Response App::render(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  return renderPng(*session, proto::parseRenderRequest(jsonBody(request)));
}

Response App::renderCurrent(const Request& request) const {
  const auto session = store_->get(request.pathParam("id"));
  return renderPng(
      *session, proto::parseRenderRequest(proto::parametersObject(request.query, kRenderTextKeys)));
}

Response App::renderPng(Session& session, const proto::RenderRequest& input) const {
  const Clock::time_point start = Clock::now();
  const Session::State state = session.state();
  const Mesh2& mesh = session.mesh();
  const Eigen::MatrixX2d& pose = input.vertices ? *input.vertices : *state.pose;
  if (pose.rows() != mesh.vertexCount())
    throw proto::invalidGeometry("/vertices", "expected " + std::to_string(mesh.vertexCount()) +
                                                  " vertices, got " + std::to_string(pose.rows()));
  RenderOptions options = input.options;
  if (input.pins)
    for (int v : state.pins) options.markers.push_back(pose.row(v).transpose());
  if (input.handles)
    for (const Handle& handle : state.handles) {
      // A point handle at its vertex; a bone by the vertices nearest its
      // ends, and the segment between them.
      for (const Eigen::Vector2d& end : {handle.restFrom, handle.restTo}) {
        int nearest = handle.vertices.front();
        for (int v : handle.vertices)
          if ((mesh.vertices.row(v).transpose() - end).squaredNorm() <
              (mesh.vertices.row(nearest).transpose() - end).squaredNorm())
            nearest = v;
        options.markers.push_back(pose.row(nearest).transpose());
        if (handle.type == HandleType::Point) break;
      }
      if (handle.type == HandleType::Bone)
        options.segments.emplace_back(options.markers.end()[-2], options.markers.end()[-1]);
    }
  std::shared_ptr<const Skinning> skinning;
  Eigen::VectorXd values;
  if (input.heatmap) {
    skinning = weightsOf(session);
    const auto j = static_cast<std::size_t>(*input.heatmap);
    if (j >= skinning->handles.size())
      throw proto::invalidGeometry("/heatmap", "no handle " + std::to_string(j) +
                                                   "; the shape has " +
                                                   std::to_string(skinning->handles.size()));
    values = skinning->weights.col(static_cast<Eigen::Index>(j));
    options.vertexValues = &values;
  }
  Eigen::VectorXd depth;
  if (input.triangleDepth) {
    if (input.triangleDepth->size() != mesh.triangleCount())
      throw proto::invalidGeometry("/triangle_depth",
                                   "expected " + std::to_string(mesh.triangleCount()) +
                                       " depths (one per triangle), got " +
                                       std::to_string(input.triangleDepth->size()));
    depth = *input.triangleDepth;
    options.triangleDepth = &depth;
  } else if (input.pinDepth) {
    const std::int64_t work =
        std::int64_t{mesh.triangleCount()} * static_cast<std::int64_t>(state.pins.size());
    if (work > options_.limits.maxPinDepthWork)
      throw proto::ApiError(413, "payload_too_large",
                            "pin_depth on " + std::to_string(mesh.triangleCount()) +
                                " triangles and " + std::to_string(state.pins.size()) +
                                " pins is over the server's limit; send triangle_depth instead",
                            "/pin_depth");
    if (input.pinDepth->size() != static_cast<Eigen::Index>(state.pins.size()))
      throw proto::invalidGeometry("/pin_depth", "expected " + std::to_string(state.pins.size()) +
                                                     " depths (one per pin), got " +
                                                     std::to_string(input.pinDepth->size()));
    depth = proto::triangleDepthFromPins(mesh, state.pins, *input.pinDepth);
    options.triangleDepth = &depth;
  }
  const ImageRgba8 picture = proto::locatedUnder(
      "", [&] { return renderTextured(mesh, pose, session.image().get(), options); });
  const double renderMs = millisecondsSince(start);
  Response response = pngResponse(encodePng(picture, kFastPng));
  response.headers = {{"X-Render-Ms", number(renderMs)},
                      {"X-Timing-Ms", number(millisecondsSince(start))},
                      {"X-Image-Width", std::to_string(picture.width)},
                      {"X-Image-Height", std::to_string(picture.height)}};
  return response;
}

}  // namespace deform::server

#include "server/api/shapes.h"

#include <algorithm>
#include <cctype>

#include "core/base/errors.h"
#include "core/cutout/cgal_mesher.h"
#include "core/cutout/cutout.h"
#include "core/mesh/locator.h"
#include "core/mesh/pins.h"
#include "core/image/image.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "proto/image_codec.h"
#include "proto/skinning_codec.h"
#include "server/http/negotiation.h"
#include "server/http/replies.h"

namespace deform::server {

namespace {

/// Parameters of a cut-out upload that are text even when they look like numbers.
const std::vector<std::string> kCutoutTextKeys = {"name", "density"};

/// Where a mesh of `source` keeps its vertices or triangles.
std::string meshPointer(proto::MeshSource source, const char* json) {
  return source == proto::MeshSource::Json  ? std::string(json)
         : source == proto::MeshSource::Obj ? "/obj"
                                            : "/off";
}

proto::ApiError tooLarge(const std::string& what, int count, int limit, std::string pointer) {
  return proto::ApiError(413, "payload_too_large",
                         "the mesh has " + std::to_string(count) + " " + what + "; at most " +
                             std::to_string(limit) + " are accepted",
                         std::move(pointer));
}

/// Outlines of the picture's opaque (or foreground) regions.
std::vector<Polygon> outlinesOf(const ImageRgba8& image, const proto::CutoutRequest& input) {
  try {
    return traceOutlines(image, input.cutout);
  } catch (const InvalidInput& e) {
    throw proto::ApiError(422, "invalid_image",
                          std::string(e.what()) + "; lower alpha_threshold or color_tolerance",
                          "/image");
  }
}

Mesh2 meshOf(const std::vector<Polygon>& polygons, const MeshingOptions& meshing) {
  try {
    return meshPolygons(polygons, meshing);
  } catch (const NumericalFailure& e) {
    throw proto::ApiError(422, "numerical_failure",
                          std::string("the picture could not be meshed: ") + e.what() +
                              " (at most " + std::to_string(meshing.maxVertices) +
                              " vertices; a larger max_area or a coarser density needs fewer)",
                          "/max_area");
  }
}

proto::ShapeInfo infoOf(const Session& session) {
  return {session.id(), session.name(), session.mesh(), session.report()};
}

}  // namespace

Response ShapesApi::create(const Request& request) const {
  if (const auto upload = pictureUpload(request, kCutoutTextKeys))
    return createCutout(*upload->bytes, upload->params);
  const ApiLimits& limits = context_.limits;
  MeshTextLimits textLimits;
  textLimits.maxVertices = limits.maxVertices;
  textLimits.maxTriangles = limits.maxTriangles;
  proto::CreateShapeRequest input = proto::parseCreateShapeRequest(jsonBody(request), textLimits);
  if (input.mesh.vertexCount() > limits.maxVertices)
    throw tooLarge("vertices", input.mesh.vertexCount(), limits.maxVertices,
                   meshPointer(input.source, "/mesh/vertices"));
  if (input.mesh.triangleCount() > limits.maxTriangles)
    throw tooLarge("triangles", input.mesh.triangleCount(), limits.maxTriangles,
                   meshPointer(input.source, "/mesh/triangles"));
  MeshReport report;
  try {
    report = validateMesh(input.mesh);
  } catch (const InvalidInput& e) {
    throw proto::meshError(e, input.source);
  }
  auto session =
      context_.store.create(std::move(input.name), std::move(input.mesh), std::move(report));
  return created(proto::createShapeResponse(infoOf(*session)), "/v1/shapes/" + session->id());
}

namespace {

/// A picture's shape traced and meshed with a cut-out request's parameters.
struct MeshedPicture {
  Mesh2 mesh;
  MeshReport report;
};

MeshedPicture meshPicture(const ImageRgba8& image, const proto::CutoutRequest& input, int maxVertices) {
  const std::vector<Polygon> polygons = outlinesOf(image, input);
  MeshingOptions meshing = input.meshing;
  meshing.maxVertices = std::max(3, maxVertices);
  MeshedPicture meshed{meshOf(polygons, meshing), {}};
  meshed.report = proto::locatedUnder("/image", [&] { return validateMesh(meshed.mesh); });
  return meshed;
}

/// The pins of `from` carried to `mesh`: each at its rest point, kept when
/// that point is inside the new shape and no pin kept before holds it.
/// @param kept     the indices (in `from`) of the pins returned, in order
/// @param dropped  the others
std::vector<PinSpec> carriedPins(const Mesh2& from, const std::vector<MeshPin>& pins,
                                 const Mesh2& mesh, std::vector<int>& kept, std::vector<int>& dropped) {
  const PointLocator locator(mesh);
  std::vector<PinSpec> specs;
  for (std::size_t p = 0; p < pins.size(); ++p) {
    const Eigen::Vector2d at = pins[p].rest(from);
    if (locator.locate(at).inside) {
      specs.emplace_back().point = at;
      kept.push_back(static_cast<int>(p));
    } else {
      dropped.push_back(static_cast<int>(p));
    }
  }
  return specs;
}

}  // namespace

Response ShapesApi::cutoutCreated(const Session& session, const proto::CutoutRequest& input,
                                  double meshMs, proto::Json extra) const {
  proto::Json body = proto::createShapeResponse(infoOf(session));
  body["image"] = {{"width", session.image()->width}, {"height", session.image()->height}};
  body["cutout"] = proto::cutoutParametersJson(input);
  body["cutout"]["milliseconds"] = meshMs;
  for (auto& [key, value] : extra.items()) body[key] = std::move(value);
  return created(body, "/v1/shapes/" + session.id());
}

Response ShapesApi::createCutout(const std::string& bytes, const proto::Json& params) const {
  proto::CutoutRequest input = proto::parseCutoutParameters(params);
  const Clock::time_point start = Clock::now();
  ImageRgba8 image = decodePicture(bytes, context_.limits.maxImagePixels);
  MeshedPicture meshed = meshPicture(image, input, context_.limits.maxVertices);
  const double meshMs = millisecondsSince(start);
  const auto picture = std::make_shared<const ImageRgba8>(std::move(image));
  auto session = context_.store.create(input.name, std::move(meshed.mesh), std::move(meshed.report),
                                       picture, bytes);
  return cutoutCreated(*session, input, meshMs);
}

Response ShapesApi::remesh(const Request& request) const {
  const auto source = context_.store.get(request.pathParam("id"));
  const std::shared_ptr<const ImageRgba8> picture = source->image();
  if (!picture)
    throw proto::notFound("the shape " + source->id() +
                          " was made from a mesh and has no picture to mesh again");
  // The mesher's parameters travel in the query string, as with an upload.
  proto::Json params = proto::parametersObject(request.query, kCutoutTextKeys);
  if (!params.contains("name")) params["name"] = source->name();
  const proto::CutoutRequest input = proto::parseCutoutParameters(params);
  const Clock::time_point start = Clock::now();
  MeshedPicture meshed = meshPicture(*picture, input, context_.limits.maxVertices);
  const double meshMs = millisecondsSince(start);

  // Pins whose points are still inside, resolved on the new mesh; one that
  // another kept pin already holds is dropped too.
  const Session::State state = source->state();
  std::vector<int> kept, dropped;
  std::vector<PinSpec> specs = carriedPins(source->mesh(), state.pins, meshed.mesh, kept, dropped);
  const Mesh2 mesh = meshed.mesh;
  const MeshReport report = meshed.report;
  const std::vector<std::uint8_t> png = encodePng(*picture, kFastPng);
  auto session = context_.store.create(
      input.name, std::move(meshed.mesh), std::move(meshed.report), picture,
      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  std::shared_ptr<const ArapDeformer> deformer;
  while (!specs.empty()) {
    try {
      std::vector<MeshPin> pins = resolvePins(mesh, report, specs);
      Session::Change change = session->beginChange();
      deformer = session->setPins(std::move(pins));
      context_.store.commit(change);
      break;
    } catch (const InvalidInput& e) {
      // A pin error names the pin first ("i" or "i/point"); anything else is not a pin's.
      const std::string& location = e.location();
      if (location.empty() || !std::isdigit(static_cast<unsigned char>(location[0]))) throw;
      const std::size_t at = std::stoul(location);
      if (at >= specs.size()) throw;
      dropped.push_back(kept[at]);
      kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(at));
      specs.erase(specs.begin() + static_cast<std::ptrdiff_t>(at));
    }
  }
  std::sort(dropped.begin(), dropped.end());
  const Session::State now = session->state();
  proto::Json extra = {{"source", source->id()},
                       {"pins", proto::pinsJson(mesh, now.pins)},
                       {"kept_pins", kept},
                       {"dropped_pins", dropped}};
  return cutoutCreated(*session, input, meshMs, std::move(extra));
}

Response ShapesApi::list(const Request& request) const {
  context_.guard.checkListing(request);
  const proto::ShapePageQuery query =
      proto::parseShapePageQuery(request.queryParam("limit"), request.queryParam("after"));
  const SummaryPage page = context_.store.page(static_cast<std::size_t>(query.limit), query.after);
  std::vector<proto::Json> summaries;
  summaries.reserve(page.sessions.size());
  for (const SessionSummary& s : page.sessions)
    summaries.push_back(
        proto::shapeSummary(s.id, s.name, s.vertexCount, s.triangleCount, s.components));
  return json(200, proto::shapeListResponse(std::move(summaries), page.next));
}

Response ShapesApi::sample(const Request&) const {
  const auto session = context_.sampleId.empty() ? nullptr : context_.store.find(context_.sampleId);
  if (!session) throw proto::notFound("this server has no sample shape");
  const Session::State state = session->state();
  return json(200, proto::shapeResponse(infoOf(*session), state.pins, *state.pose));
}

Response ShapesApi::get(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const Session::State state = session->state();
  proto::Json body = proto::shapeResponse(infoOf(*session), state.pins, *state.pose);
  if (const auto& image = session->image())
    body["image"] = {{"width", image->width}, {"height", image->height}};
  if (!state.handles.empty())
    proto::addHandles(body, state.handles, state.skinning ? &state.skinning->report : nullptr,
                      state.weightsJob);
  return json(200, body);
}

Response ShapesApi::remove(const Request& request) const {
  const std::string id = request.pathParam("id");
  if (!context_.store.remove(id)) throw proto::notFound("no shape with id \"" + id + "\"");
  return noContent();
}

Response ShapesApi::sourceImage(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  if (!session->image())
    throw proto::notFound("the shape " + session->id() +
                          " was made from a mesh and has no picture");
  return picture("image/png", encodePng(*session->image(), kFastPng));
}

}  // namespace deform::server

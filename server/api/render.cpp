#include "server/api/render.h"

#include <algorithm>

#include "core/image/image.h"
#include "core/methods/mls.h"
#include "core/render/depth.h"
#include "core/render/markers.h"
#include "core/render/raster.h"
#include "proto/binary_reply.h"
#include "proto/errors.h"
#include "proto/pose_codec.h"
#include "server/http/negotiation.h"
#include "server/http/replies.h"
#include "server/skinning.h"

namespace deform::server {

namespace {

/// Parameters of a warp that are text even when they look like numbers.
const std::vector<std::string> kWarpTextKeys = {"variant", "background"};
/// The same for render parameters.
const std::vector<std::string> kRenderTextKeys = {"background", "viewport"};

/// Marks the handles in `pose`: a point handle at its vertex; a bone by the
/// vertices nearest its rest ends, and the segment between them.
void markHandles(const Mesh2& mesh, const Eigen::MatrixX2d& pose,
                 const std::vector<Handle>& handles, RenderOptions& options) {
  for (const Handle& handle : handles) {
    for (const Eigen::Vector2d& end : {handle.restFrom, handle.restTo}) {
      const int vertex = nearestVertex(mesh.vertices, handle.vertices, end);
      options.markers.push_back(pose.row(vertex).transpose());
      if (handle.type == HandleType::Point) break;
    }
    if (handle.type == HandleType::Bone)
      options.segments.emplace_back(options.markers.end()[-2], options.markers.end()[-1]);
  }
}

/// Handle j's weights for a heat map.
/// @throws proto::ApiError 422 at "/heatmap" when there is no handle j
Eigen::VectorXd heatmapValues(const Skinning& skinning, int heatmap) {
  const auto j = static_cast<std::size_t>(heatmap);
  if (j >= skinning.handles.size())
    throw proto::invalidGeometry("/heatmap", "no handle " + std::to_string(j) + "; the shape has " +
                                                 std::to_string(skinning.handles.size()));
  return skinning.weights.col(static_cast<Eigen::Index>(j));
}

/// A warp's control points, bounded before the picture is decoded.
void checkWarpPoints(std::int64_t points, const ApiLimits& limits) {
  if (points > limits.maxWarpPoints)
    throw proto::ApiError(413, "payload_too_large",
                          std::to_string(points) + " control points; at most " +
                              std::to_string(limits.maxWarpPoints) + " are accepted",
                          "/rest");
}

/// Each grid node weighs every control point: bound the product before the
/// warp starts (a 64-megapixel picture at cell 1 with 200 points took 80 s
/// and 2.6 GB).
void checkWarpWork(const ImageRgba8& image, int cellSize, std::int64_t points,
                   const ApiLimits& limits) {
  const std::int64_t cell = std::max(1, cellSize);
  const std::int64_t nodes = (image.width / cell + 2) * (image.height / cell + 2);
  if (nodes * points > limits.maxWarpWork)
    throw proto::ApiError(413, "payload_too_large",
                          "the warp would weigh " + std::to_string(points) + " control points at " +
                              std::to_string(nodes) + " grid nodes, over the server's limit of " +
                              std::to_string(limits.maxWarpWork) +
                              " (grid nodes × points): use a larger cell_size or fewer points",
                          "/cell_size");
}

ImageRgba8 warped(const ImageRgba8& image, const proto::WarpRequest& input) {
  try {
    return warpImage(image, input.rest, input.targets, input.options);
  } catch (const InvalidInput& e) {
    const std::string& location = e.location();
    const std::string pointer = location == "cellSize" ? "/cell_size"
                                : location.empty()     ? "/rest"
                                                       : "/" + location;
    throw proto::invalidGeometry(pointer, e.what());
  }
}

}  // namespace

Response RenderApi::render(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  // The body is optional (OpenAPI): none asks for every default, as {} does.
  const proto::Json body = request.body.empty() ? proto::Json::object() : jsonBody(request);
  return renderPng(*session, proto::parseRenderRequest(body));
}

Response RenderApi::renderCurrent(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  return renderPng(
      *session, proto::parseRenderRequest(proto::parametersObject(request.query, kRenderTextKeys)));
}

Response RenderApi::renderPng(Session& session, const proto::RenderRequest& input) const {
  const Clock::time_point start = Clock::now();
  const Session::State state = session.state();
  const Mesh2& mesh = session.mesh();
  const Eigen::MatrixX2d& pose = input.vertices ? *input.vertices : *state.pose;
  if (pose.rows() != mesh.vertexCount())
    throw proto::invalidGeometry("/vertices", "expected " + std::to_string(mesh.vertexCount()) +
                                                  " vertices, got " + std::to_string(pose.rows()));
  RenderOptions options = input.options;
  if (input.pins)
    for (const MeshPin& pin : state.pins) options.markers.push_back(pin.at(mesh, pose));
  if (input.handles) markHandles(mesh, pose, state.handles, options);
  Eigen::VectorXd values;
  if (input.heatmap) {
    values = heatmapValues(*context_.weights.weightsOf(session), *input.heatmap);
    options.vertexValues = &values;
  }
  const std::optional<Eigen::VectorXd> depth = triangleDepthOf(mesh, state, input);
  if (depth) options.triangleDepth = &*depth;
  const ImageRgba8 drawn = proto::locatedUnder(
      "", [&] { return renderTextured(mesh, pose, session.image().get(), options); });
  const double renderMs = millisecondsSince(start);
  const std::vector<std::uint8_t> png = encodePng(drawn, kFastPng);
  return picture(
      "image/png", png,
      proto::renderHeaders(renderMs, millisecondsSince(start), drawn.width, drawn.height));
}

std::optional<Eigen::VectorXd> RenderApi::triangleDepthOf(const Mesh2& mesh,
                                                          const Session::State& state,
                                                          const proto::RenderRequest& input) const {
  if (input.triangleDepth) {
    if (input.triangleDepth->size() != mesh.triangleCount())
      throw proto::invalidGeometry("/triangle_depth",
                                   "expected " + std::to_string(mesh.triangleCount()) +
                                       " depths (one per triangle), got " +
                                       std::to_string(input.triangleDepth->size()));
    return *input.triangleDepth;
  }
  if (!input.pinDepth) return std::nullopt;
  const std::int64_t work =
      std::int64_t{mesh.triangleCount()} * static_cast<std::int64_t>(state.pins.size());
  if (work > context_.limits.maxPinDepthWork)
    throw proto::ApiError(413, "payload_too_large",
                          "pin_depth on " + std::to_string(mesh.triangleCount()) +
                              " triangles and " + std::to_string(state.pins.size()) +
                              " pins is over the server's limit; send triangle_depth instead",
                          "/pin_depth");
  if (input.pinDepth->size() != static_cast<Eigen::Index>(state.pins.size()))
    throw proto::invalidGeometry("/pin_depth", "expected " + std::to_string(state.pins.size()) +
                                                   " depths (one per pin), got " +
                                                   std::to_string(input.pinDepth->size()));
  return triangleDepthFromPins(mesh, state.pins, *input.pinDepth);
}

Response RenderApi::warp(const Request& request) const {
  const Clock::time_point start = Clock::now();
  const auto upload = pictureUpload(request, kWarpTextKeys);
  if (!upload)
    throw proto::ApiError(415, "unsupported_media_type",
                          "send the picture as the body (Content-Type image/png, or another "
                          "image type) or as the part \"image\" of a multipart/form-data body");
  const proto::WarpRequest input = proto::parseWarpParameters(upload->params);
  const auto points = static_cast<std::int64_t>(input.rest.rows());
  checkWarpPoints(points, context_.limits);
  const ImageRgba8 image = decodePicture(*upload->bytes, context_.limits.maxImagePixels);
  checkWarpWork(image, input.options.cellSize, points, context_.limits);
  const ImageRgba8 result = warped(image, input);
  const double warpMs = millisecondsSince(start);
  const std::vector<std::uint8_t> png = encodePng(result, kFastPng);
  return picture("image/png", png, proto::warpHeaders(warpMs, millisecondsSince(start)));
}

}  // namespace deform::server

#include "server/api/poses.h"

#include <array>

#include "core/base/errors.h"
#include "core/image/image.h"
#include "core/methods/arap_interpolation.h"
#include "core/render/frames.h"
#include "proto/binary_reply.h"
#include "proto/errors.h"
#include "server/http/negotiation.h"

namespace deform::server {

namespace {

proto::ApiError wrongVertexCount(const std::string& pointer, Eigen::Index expected,
                                 Eigen::Index given) {
  return proto::invalidGeometry(
      pointer, "expected " + std::to_string(expected) + " vertices, got " + std::to_string(given));
}

/// A stored pose of the state, by name.
/// @throws proto::ApiError 422 at `<pointer>/pose`, listing the stored names
Eigen::MatrixX2d storedPose(const Session::State& state, const std::string& name,
                            const std::string& pointer) {
  const auto it = state.poses.find(name);
  if (it != state.poses.end()) return *it->second;
  std::string names;
  for (const auto& entry : state.poses) names += (names.empty() ? "" : ", ") + entry.first;
  throw proto::invalidGeometry(
      pointer + "/pose", "the shape has no pose named \"" + name +
                             "\" (stored: " + (names.empty() ? std::string("none") : names) + ")");
}

/// The positions a pose reference of the request stands for.
Eigen::MatrixX2d resolvePose(const Mesh2& mesh, const Session::State& state,
                             const proto::PoseRef& ref, const std::string& pointer) {
  switch (ref.kind) {
    case proto::PoseRef::Kind::Rest:
      return mesh.vertices;
    case proto::PoseRef::Kind::Current:
      return *state.pose;
    case proto::PoseRef::Kind::Stored:
      return storedPose(state, ref.name, pointer);
    case proto::PoseRef::Kind::Vertices:
      if (ref.vertices.rows() != mesh.vertexCount())
        throw wrongVertexCount(pointer + "/vertices", mesh.vertexCount(), ref.vertices.rows());
      return ref.vertices;
  }
  return mesh.vertices;
}

proto::ApiError tooManyFrames(const std::string& what, std::int64_t size, std::int64_t limit) {
  return proto::ApiError(413, "payload_too_large",
                         what + " would be " + std::to_string(size) +
                             ", over the server's limit of " + std::to_string(limit) +
                             "; ask for fewer frames",
                         "/t");
}

/// What the client accepts: pictures (PNG strip or GIF), binary blocks, JSON.
bool acceptsPictures(const Request& request) {
  return accepts(request, "image/png") || accepts(request, "image/gif");
}

/// The answer's size in frames × vertices, bounded before the frames are made.
void checkFrameVertices(const Request& request, const proto::InterpolateRequest& input,
                        const Mesh2& mesh, const ApiLimits& limits) {
  const std::int64_t frameVertices = static_cast<std::int64_t>(input.t.size()) * mesh.vertexCount();
  if (frameVertices > limits.maxFrameVertices)
    throw tooManyFrames("frames × vertices", frameVertices, limits.maxFrameVertices);
  // A JSON vertex costs about 40 bytes of text and a few times that while
  // the answer is built: 1,000 frames of 19,881 vertices made a 772 MB
  // answer and took 3.2 GB. Binary frames are 8 or 16 bytes a vertex.
  const bool asJson = !acceptsPictures(request) && !acceptsOctetStream(request);
  if (asJson && frameVertices > limits.maxJsonFrameVertices)
    throw proto::ApiError(413, "payload_too_large",
                          "frames × vertices as JSON would be " + std::to_string(frameVertices) +
                              ", over the server's limit of " +
                              std::to_string(limits.maxJsonFrameVertices) +
                              "; ask for binary frames (Accept: application/octet-stream) or "
                              "fewer frames",
                          "/t");
}

/// The pictures' size, bounded before they are drawn.
void checkFramePixels(const proto::InterpolateRequest& input, bool gif, const ApiLimits& limits) {
  // The frames' height is not known before they are framed: bound it by
  // the widest aspect ratio a frame can have (a box 8 times as tall).
  const std::int64_t framePixels =
      static_cast<std::int64_t>(input.t.size()) * input.frameWidth * input.frameWidth * 8;
  if (framePixels > limits.maxFramePixels)
    throw tooManyFrames("frames × pixels (at most)", framePixels, limits.maxFramePixels);
  if (input.t.size() * static_cast<std::size_t>(input.frameWidth) > 16384 && !gif)
    throw proto::invalidField("/frame_width",
                              "a strip is at most 16,384 pixels wide; use fewer "
                              "frames or a smaller frame_width");
}

}  // namespace

Response PosesApi::store(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  proto::StorePoseRequest input = proto::parseStorePoseRequest(jsonBody(request));
  std::shared_ptr<const Eigen::MatrixX2d> pose;
  if (input.vertices) {
    if (input.vertices->rows() != session->mesh().vertexCount())
      throw wrongVertexCount("/vertices", session->mesh().vertexCount(), input.vertices->rows());
    pose = std::make_shared<const Eigen::MatrixX2d>(std::move(*input.vertices));
  } else {
    pose = session->state().pose;
  }
  const std::int64_t stored = std::int64_t{session->mesh().vertexCount()} *
                              static_cast<std::int64_t>(session->poseNames().size() + 1);
  if (stored > context_.limits.maxPoseVertices && !session->pose(input.name))
    throw proto::ApiError(409, "too_many_poses",
                          "the shape's stored poses would hold " + std::to_string(stored) +
                              " vertices, over the server's limit of " +
                              std::to_string(context_.limits.maxPoseVertices) +
                              "; delete one first",
                          "/name");
  Session::Change change = session->beginChange();
  const bool replaced = session->storePose(input.name, pose);
  context_.store.commit(change);
  Response response = json(replaced ? 200 : 201, proto::poseResponse(input.name, *pose));
  response.headers.emplace_back("Location", "/v1/shapes/" + session->id() + "/poses/" + input.name);
  return response;
}

Response PosesApi::list(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  return json(200, proto::poseListResponse(session->poseNames()));
}

Response PosesApi::get(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const std::string name = request.pathParam("name");
  const auto pose = session->pose(name);
  if (!pose) throw proto::notFound("the shape has no pose named \"" + name + "\"");
  return json(200, proto::poseResponse(name, *pose));
}

Response PosesApi::remove(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const std::string name = request.pathParam("name");
  Session::Change change = session->beginChange();
  if (!session->removePose(name))
    throw proto::notFound("the shape has no pose named \"" + name + "\"");
  context_.store.commit(change);
  return noContent();
}

Response PosesApi::interpolate(const Request& request) const {
  const Clock::time_point start = Clock::now();
  const auto session = context_.store.get(request.pathParam("id"));
  const proto::InterpolateRequest input =
      proto::parseInterpolateRequest(jsonBody(request), context_.limits.interpolation);
  const Mesh2& mesh = session->mesh();
  const Session::State state = session->state();
  const Eigen::MatrixX2d from = resolvePose(mesh, state, input.from, "/from");
  const Eigen::MatrixX2d to = resolvePose(mesh, state, input.to, "/to");
  if (input.anchor && *input.anchor >= mesh.vertexCount())
    throw proto::invalidGeometry("/anchor", "vertex " + std::to_string(*input.anchor) +
                                                " is out of range; the shape has " +
                                                std::to_string(mesh.vertexCount()));
  checkFrameVertices(request, input, mesh, context_.limits);
  const Frames frames = computeFrames(*session, input, from, to);

  if (acceptsPictures(request)) {
    const bool gif = accepts(request, "image/gif") && !accepts(request, "image/png");
    return framePictures(*session, input, frames.poses, gif, start);
  }
  if (acceptsOctetStream(request))
    return binary(proto::framesReply(frames.poses, input.t, mesh.vertexCount(),
                                     proto::parseDtype(request.queryParam("dtype")),
                                     [&] { return millisecondsSince(start); }));
  return json(200,
              proto::interpolateResponse(input.method, input.t, frames.poses, frames.precomputeMs,
                                         frames.framesMs, millisecondsSince(start)));
}

PosesApi::Frames PosesApi::computeFrames(Session& session, const proto::InterpolateRequest& input,
                                         const Eigen::MatrixX2d& from,
                                         const Eigen::MatrixX2d& to) const {
  Frames frames;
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
      const Mesh2& mesh = session.mesh();
      const auto interpolator = session.interpolator(
          from, to, options,
          [&] { return std::make_shared<const ArapInterpolator>(mesh, from, to, options); }, built);
      frames.precomputeMs = built ? millisecondsSince(precomputeStart) : 0.0;
      if (built) context_.metrics.observePrecompute("interpolation", frames.precomputeMs / 1000);
      framesStart = Clock::now();
      for (double t : input.t) frames.poses.push_back(interpolator->frame(t));
    } else {
      framesStart = Clock::now();
      for (double t : input.t) frames.poses.push_back(linearBlend(from, to, t));
    }
  } catch (const InvalidInput& e) {
    throw proto::invalidGeometry(proto::interpolationPointer(e.location()), e.what());
  }
  frames.framesMs = millisecondsSince(framesStart);
  // Poses near the largest double overflow the frames' solve or blend.
  for (const Eigen::MatrixX2d& frame : frames.poses)
    if (!frame.allFinite())
      throw proto::invalidGeometry(
          "/to", "a frame overflows (a coordinate is not finite): the poses are too far apart");
  return frames;
}

Response PosesApi::framePictures(const Session& session, const proto::InterpolateRequest& input,
                                 const std::vector<Eigen::MatrixX2d>& frames, bool gif,
                                 Clock::time_point start) const {
  checkFramePixels(input, gif, context_.limits);
  // A GIF keeps no transparency: its frames get a white background.
  const std::array<std::uint8_t, 4> background =
      gif ? std::array<std::uint8_t, 4>{255, 255, 255, 255}
          : std::array<std::uint8_t, 4>{0, 0, 0, 0};
  const std::vector<ImageRgba8> pictures = proto::locatedUnder("", [&] {
    return renderFrames(session.mesh(), session.image().get(), frames, input.frameWidth,
                        background);
  });
  const std::vector<std::uint8_t> bytes =
      gif ? encodeGif(pictures, input.fps) : encodePng(composeStrip(pictures), kFastPng);
  return picture(gif ? "image/gif" : "image/png", bytes,
                 proto::framePicturesHeaders(frames.size(), millisecondsSince(start)));
}

}  // namespace deform::server

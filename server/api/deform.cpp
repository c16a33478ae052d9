#include "server/api/deform.h"

#include "core/mesh/pins.h"
#include "proto/binary_reply.h"
#include "proto/errors.h"
#include "proto/skinning_codec.h"
#include "server/http/negotiation.h"
#include "server/skinning.h"

namespace deform::server {

namespace {

proto::Dtype dtypeOf(const Request& request) {
  return proto::parseDtype(request.queryParam("dtype"));
}

}  // namespace

Response DeformApi::setPins(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const std::vector<PinSpec> specs = proto::parsePinsRequest(jsonBody(request));
  if (specs.size() > static_cast<std::size_t>(context_.limits.maxPins))
    throw proto::ApiError(413, "payload_too_large",
                          "at most " + std::to_string(context_.limits.maxPins) + " pins", "/pins");
  std::vector<MeshPin> pins = proto::locatedUnder(
      "/pins", [&] { return resolvePins(session->mesh(), session->report(), specs); });
  Session::Change change = session->beginChange();
  const auto deformer = proto::locatedUnder("/pins", [&] { return session->setPins(pins); });
  if (deformer) context_.metrics.observePrecompute("arap", deformer->precomputeMs() / 1000);
  context_.store.commit(change);
  return json(200, proto::pinsResponse(session->mesh(), pins, deformer.get()));
}

Response DeformApi::deform(const Request& request) const {
  const Clock::time_point start = Clock::now();
  const auto session = context_.store.get(request.pathParam("id"));
  const proto::DeformRequest input =
      isOctetStream(request)
          ? proto::parseBinaryDeformRequest(request.body, request.query, deformMethodSyntax())
          : proto::parseDeformRequest(jsonBody(request), deformMethodSyntax());
  // Before the solve, so that a bad list leaves the pose as it was.
  proto::checkReturnVertices(input.returnVertices, session->mesh().vertexCount());
  const DeformMethod& method = deformMethod(input.method);
  switch (method.driver) {
    case MethodDriver::Handles:
      return deformLbs(request, *session, method, input, start);
    case MethodDriver::Pins:
      return deformPinMethod(request, *session, method, input, start);
    case MethodDriver::SessionArap:
      break;
  }
  return deformArap(request, *session, input, start);
}

Response DeformApi::deformArap(const Request& request, Session& session,
                               const proto::DeformRequest& input, Clock::time_point start) const {
  const proto::Dtype dtype = dtypeOf(request);
  ArapResult result = session.deform(input.targets, input.options);
  proto::keepReturnedVertices(result.vertices, input.returnVertices);
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request)) return binary(proto::arapVerticesReply(result, dtype, totalMs));
  return json(200, proto::deformResponse(input.method, result, totalMs));
}

Response DeformApi::deformPinMethod(const Request& request, Session& session,
                                    const DeformMethod& method, const proto::DeformRequest& input,
                                    Clock::time_point start) const {
  const proto::Dtype dtype = dtypeOf(request);
  const std::int64_t entries = std::int64_t{session.mesh().vertexCount()} *
                               (static_cast<std::int64_t>(input.targets.rows()) + 3);
  if (method.dense && entries > context_.limits.maxDenseEntries)
    throw proto::ApiError(413, "payload_too_large",
                          input.method + " keeps a dense table of vertices × pins: " +
                              std::to_string(entries) + " entries, over the server's limit of " +
                              std::to_string(context_.limits.maxDenseEntries) +
                              "; use fewer pins, or arap / arap-two-step",
                          "/targets");
  Session::MethodResult result = proto::locatedAsPinMethod(input.method, [&] {
    return session.deformWith(method, {input.alpha, input.regularization}, input.targets,
                              input.options.pinAngles);
  });
  proto::keepReturnedVertices(result.vertices, input.returnVertices);
  if (result.precomputeMs > 0)
    context_.metrics.observePrecompute(input.method, result.precomputeMs / 1000);
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request))
    return binary(proto::pinMethodVerticesReply(result.vertices, dtype, totalMs, result.solveMs,
                                                result.precomputeMs));
  return json(200, proto::pinMethodDeformResponse(input.method, result.vertices,
                                                  result.precomputeMs, result.solveMs, totalMs));
}

Response DeformApi::deformLbs(const Request& request, Session& session, const DeformMethod& method,
                              const proto::DeformRequest& input, Clock::time_point start) const {
  const proto::Dtype dtype = dtypeOf(request);
  const auto skinning = context_.weights.weightsOf(session);
  const std::vector<Affine2> affine = proto::handleTransforms(input.transforms, skinning->handles);
  const Clock::time_point blendStart = Clock::now();
  const auto pose = std::make_shared<const Eigen::MatrixX2d>(
      proto::locatedUnder("", [&] { return skinning->blend.deform(affine); }));
  const double blendMs = millisecondsSince(blendStart);
  session.setPose(pose);
  // The session's pose is shared: only a subset is copied out of it.
  const Eigen::MatrixX2d subset = input.returnVertices.empty()
                                      ? Eigen::MatrixX2d()
                                      : proto::verticesAt(*pose, input.returnVertices);
  const Eigen::MatrixX2d& answer = input.returnVertices.empty() ? *pose : subset;
  const double totalMs = millisecondsSince(start);
  if (acceptsOctetStream(request))
    return binary(proto::blendVerticesReply(answer, dtype, totalMs, blendMs));
  return json(200, proto::lbsDeformResponse(method.name, answer, blendMs, totalMs));
}

}  // namespace deform::server

#include "server/api/skinning.h"

#include "core/image/image.h"
#include "core/render/heatmap.h"
#include "proto/binary_reply.h"
#include "proto/errors.h"
#include "proto/skinning_codec.h"
#include "server/http/negotiation.h"
#include "server/http/replies.h"
#include "server/skinning.h"

namespace deform::server {

namespace {

/// The handle index of a heat-map name: "3" of "/weights/3.png".
/// @throws proto::ApiError 404 when it is not a decimal index
std::size_t handleIndexOf(const std::string& text) {
  if (text.empty() || text.size() > 9 || text.find_first_not_of("0123456789") != std::string::npos)
    throw proto::notFound("no heat map named \"" + text + ".png\"; handles are numbered from 0");
  return std::stoul(text);
}

/// Vertices × handles: the size of a weight table, and the cost of its job.
std::int64_t weightWork(const Session& session, std::size_t handles) {
  return std::int64_t{session.mesh().vertexCount()} * static_cast<std::int64_t>(handles);
}

}  // namespace

std::optional<Response> SkinningApi::queueFull(std::int64_t work) const {
  if (work <= context_.options.backgroundWeightsWork) return std::nullopt;
  const JobRegistry::Load load = context_.jobs.load();
  if (load.queued + load.running < static_cast<std::size_t>(context_.limits.maxJobs))
    return std::nullopt;
  Response busy = errorResponse(std::make_exception_ptr(proto::ApiError(
      429, "too_many_jobs",
      std::to_string(load.queued + load.running) +
          " weight computations are queued or running, the server's limit; retry later")));
  busy.headers.emplace_back("Retry-After", "5");
  return busy;
}

Response SkinningApi::setHandles(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const std::vector<HandleSpec> specs = proto::parseHandlesRequest(jsonBody(request));
  const std::int64_t entries = weightWork(*session, specs.size());
  if (entries > context_.limits.maxWeightEntries)
    throw proto::ApiError(413, "payload_too_large",
                          std::to_string(specs.size()) + " handles on " +
                              std::to_string(session->mesh().vertexCount()) + " vertices need " +
                              std::to_string(entries) + " weights, over the server's limit of " +
                              std::to_string(context_.limits.maxWeightEntries) +
                              " (vertices × handles)",
                          "/handles");
  std::vector<Handle> handles = proto::locatedUnder(
      "/handles", [&] { return resolveHandles(session->mesh(), session->report(), specs); });
  const std::int64_t work = weightWork(*session, handles.size());
  // A set that will need a job is refused while the job queue is full,
  // before it replaces the session's handles.
  if (!handles.empty())
    if (auto busy = queueFull(work)) return std::move(*busy);
  Session::Change stored = session->beginChange();
  const Session::HandlesChange change = session->setHandles(handles);
  context_.store.commit(stored);
  if (change.skinning)
    return json(200, proto::handlesResponse(change.skinning->handles, change.skinning->report));
  if (!change.job.empty()) return accepted(change.job, handles);
  if (handles.empty()) return json(200, proto::handlesResponse({}, {}));
  if (work <= context_.options.backgroundWeightsWork)
    return json(200, context_.weights.compute(session, std::move(handles), change.generation, {}));
  const std::string job = context_.weights.startJob(session, handles, change.generation);
  session->setWeightsJob(change.generation, job);
  return accepted(job, handles);
}

Response SkinningApi::getJob(const Request& request) const {
  const std::string id = request.pathParam("id");
  const auto job = context_.jobs.find(id);
  if (!job) throw proto::notFound("no job with id \"" + id + "\"");
  return json(200,
              proto::jobResponse(job->id, job->status, job->progress,
                                 job->status == proto::JobStatus::Done ? &job->result : nullptr,
                                 job->status == proto::JobStatus::Failed ? &job->error : nullptr));
}

Response SkinningApi::getWeights(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const proto::Dtype dtype = proto::parseDtype(request.queryParam("dtype"));
  const auto skinning = context_.weights.weightsOf(*session);
  if (!acceptsOctetStream(request)) return json(200, proto::weightsResponse(skinning->weights));
  return binary(proto::weightsReply(skinning->weights, dtype));
}

Response SkinningApi::weightsImage(const Request& request) const {
  const auto session = context_.store.get(request.pathParam("id"));
  const std::size_t j = handleIndexOf(request.pathParam("j"));
  HeatmapOptions options = proto::parseHeatmapOptions(
      request.queryParam("width"), request.queryParam("wireframe"), request.queryParam("y_up"));
  const auto skinning = context_.weights.weightsOf(*session);
  if (j >= skinning->handles.size())
    throw proto::notFound("no handle " + std::to_string(j) + "; the shape has " +
                          std::to_string(skinning->handles.size()));
  // A point handle is marked at its vertex, a bone by its segment and ends.
  const Handle& handle = skinning->handles[j];
  if (handle.type == HandleType::Bone)
    options.segments.emplace_back(handle.restFrom, handle.restTo);
  options.markers.push_back(handle.restFrom);
  if (handle.type == HandleType::Bone) options.markers.push_back(handle.restTo);
  return picture("image/png", encodePng(renderHeatmap(
                                  session->mesh(),
                                  skinning->weights.col(static_cast<Eigen::Index>(j)), options)));
}

}  // namespace deform::server

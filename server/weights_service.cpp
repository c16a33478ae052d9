#include "server/weights_service.h"

#include <spdlog/spdlog.h>

#include "core/skinning/bbw.h"
#include "proto/errors.h"
#include "proto/skinning_codec.h"
#include "server/session_file.h"
#include "server/skinning.h"

namespace deform::server {

namespace {

proto::ApiError superseded() {
  return proto::ApiError(409, "superseded",
                         "a newer handle set replaced this one before its weights were ready");
}

proto::ApiError deletedMeanwhile(const Session& session) {
  return proto::notFound("the shape " + session.id() +
                         " was deleted while its weights were computed");
}

}  // namespace

WeightsService::WeightsService(SessionStore& store, JobRegistry& jobs, Metrics& metrics)
    : store_(store), jobs_(jobs), metrics_(metrics) {}

proto::Json WeightsService::compute(const std::shared_ptr<Session>& session,
                                    std::vector<Handle> handles, std::uint64_t generation,
                                    const JobRegistry::Progress& progress) const {
  // A queued job whose handle set was replaced has nothing left to do.
  if (!session->handlesCurrent(generation)) throw superseded();
  const auto deleted = [&] { return !store_.holds(session); };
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
    if (deleted()) throw deletedMeanwhile(*session);
    throw superseded();
  } catch (...) {
    session->failWeights(generation);
    throw;
  }
  if (deleted()) throw deletedMeanwhile(*session);
  if (!session->finishWeights(generation, skinning)) throw superseded();
  metrics_.observePrecompute("weights", skinning->report.milliseconds / 1000);
  try {
    store_.persist(*session);
  } catch (const StorageError& e) {
    // The weights can be computed again; the flusher retries the write.
    spdlog::warn("session {}: its weights could not be stored yet: {}", session->id(), e.what());
  }
  return proto::handlesResponse(skinning->handles, skinning->report);
}

std::string WeightsService::startJob(const std::shared_ptr<Session>& session,
                                     std::vector<Handle> handles, std::uint64_t generation) const {
  const std::int64_t cost =
      std::int64_t{session->mesh().vertexCount()} * static_cast<std::int64_t>(handles.size());
  return jobs_.submit(
      [this, session, handles = std::move(handles),
       generation](const JobRegistry::Progress& progress) {
        return compute(session, handles, generation, progress);
      },
      session->id(), cost);
}

void WeightsService::resumeAll() {
  for (const auto& session : store_.list()) resume(session);
}

void WeightsService::resume(const std::shared_ptr<Session>& session) const {
  Session::State state = session->state();
  if (state.handles.empty() || state.skinning || !state.weightsJob.empty()) return;
  try {
    session->setWeightsJob(state.handlesGeneration,
                           startJob(session, std::move(state.handles), state.handlesGeneration));
  } catch (const std::exception& e) {
    // The queue is full: the next change of handles, or restart, tries again.
    spdlog::warn("session {}: cannot restart its weights: {}", session->id(), e.what());
  }
}

std::shared_ptr<const Skinning> WeightsService::weightsOf(Session& session) const {
  resume(session.shared_from_this());
  return session.skinning();
}

}  // namespace deform::server

#include "server/weights_service.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <thread>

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

/// How long a weights lease lasts unless renewed: a replica that died while
/// computing is taken over after this.
constexpr std::chrono::seconds kLeaseTtl{30};

/// The lease of one handle set's weights, the same on every replica.
std::string leaseKey(const Session& session, const std::vector<Handle>& handles) {
  return "weights/" + session.id() + "/" + checksumOf(proto::handlesJson(handles).dump());
}

/// A random name for this process among the replicas.
std::string newOwner() {
  std::random_device random;
  char name[24];
  std::snprintf(name, sizeof name, "%08x%08x", static_cast<unsigned>(random()),
                static_cast<unsigned>(random()));
  return name;
}

}  // namespace

WeightsService::WeightsService(SessionStore& store, JobRegistry& jobs, Metrics& metrics)
    : store_(store), jobs_(jobs), metrics_(metrics), owner_(newOwner()) {}

std::optional<proto::Json> WeightsService::awaitLease(const std::shared_ptr<Session>& session,
                                                      const std::string& key,
                                                      std::uint64_t generation) const {
  while (true) {
    const bool mine = store_.lease(key, owner_, kLeaseTtl);
    // Another replica computing these weights stores them, which makes this
    // copy of the session stale: the fresh one has them.
    if (const auto fresh = store_.find(session->id()); fresh != session) {
      if (mine) store_.release(key, owner_);
      if (!fresh) throw deletedMeanwhile(*session);
      const Session::State state = fresh->state();
      if (!state.skinning) throw superseded();
      return proto::handlesResponse(state.skinning->handles, state.skinning->report);
    }
    if (mine) return std::nullopt;
    if (stopping_) throw proto::ApiError(503, "shutting_down", "the server is stopping");
    if (!session->handlesCurrent(generation)) throw superseded();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}

proto::Json WeightsService::compute(const std::shared_ptr<Session>& session,
                                    std::vector<Handle> handles, std::uint64_t generation,
                                    const JobRegistry::Progress& progress) const {
  // A queued job whose handle set was replaced has nothing left to do.
  if (!session->handlesCurrent(generation)) throw superseded();
  // One replica computes a handle set's weights; the others wait for them.
  const std::string key = leaseKey(*session, handles);
  if (auto theirs = awaitLease(session, key, generation)) return std::move(*theirs);
  struct Release {
    SessionStore& store;
    const std::string& key;
    const std::string& owner;
    ~Release() { store.release(key, owner); }
  } release{store_, key, owner_};
  auto renewed = std::chrono::steady_clock::now();
  const auto deleted = [&] { return !store_.holds(session); };
  // Stop early once the result could no longer be used; keep the lease.
  const auto cancelled = [&] {
    if (std::chrono::steady_clock::now() - renewed > kLeaseTtl / 3) {
      renewed = std::chrono::steady_clock::now();
      try {
        store_.lease(key, owner_, kLeaseTtl);
      } catch (const std::exception& e) {
        spdlog::warn("session {}: cannot renew the weights lease: {}", session->id(), e.what());
      }
    }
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

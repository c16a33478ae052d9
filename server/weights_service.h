#pragma once
/// The weights of sessions' handle sets: computed in the request when small,
/// by a background job otherwise, and restarted after a restart or when a
/// job was lost.

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/skinning/handles.h"
#include "proto/json_text.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "server/session_store.h"

namespace deform::server {

class WeightsService {
 public:
  /// The store, jobs and metrics must outlive the service; the jobs must be
  /// stopped (their registry destroyed) before the service is.
  WeightsService(SessionStore& store, JobRegistry& jobs, Metrics& metrics);

  /// Computes the weights of handle set `generation` and installs them in
  /// the session, if it is still there and the set still current; stores
  /// the session. Cost: one BBW solve, O(#V·#H) memory.
  /// @param progress  the job's progress (may be empty)
  /// @return the handles response
  /// @throws proto::ApiError 404 not_found (the shape was deleted meanwhile),
  ///         409 superseded (a newer handle set replaced it), 503
  ///         shutting_down (stop() was called); NumericalFailure
  proto::Json compute(const std::shared_ptr<Session>& session, std::vector<Handle> handles,
                      std::uint64_t generation, const JobRegistry::Progress& progress) const;
  /// Starts a job computing the weights of handle set `generation`.
  /// @return the job's id
  /// @throws what JobRegistry::submit throws when its queue is full
  std::string startJob(const std::shared_ptr<Session>& session, std::vector<Handle> handles,
                       std::uint64_t generation) const;
  /// Starts the job for handles without weights and without a job here (the
  /// weights were not stored, or another server sharing the store was
  /// computing them when this one read the session); the store calls this for
  /// every session it reads. A full queue is logged and left for the next
  /// change or read.
  void resume(const std::shared_ptr<Session>& session) const;
  /// The session's weights (Session::skinning), restarting their job first
  /// when no one here is computing them.
  std::shared_ptr<const Skinning> weightsOf(Session& session) const;
  /// Running computations give up at their next cancellation check.
  void stop() { stopping_ = true; }

 private:
  /// Waits until this process holds the lease `key` of handle set
  /// `generation`'s weights, or until another replica that held it stored
  /// them (its answer is returned).
  std::optional<proto::Json> awaitLease(const std::shared_ptr<Session>& session,
                                        const std::string& key, std::uint64_t generation) const;

  SessionStore& store_;
  JobRegistry& jobs_;
  Metrics& metrics_;
  /// This process's name as a lease owner.
  const std::string owner_;
  std::atomic<bool> stopping_{false};
};

}  // namespace deform::server

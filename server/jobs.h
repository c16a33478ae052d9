#pragma once
/// Background jobs: work that takes longer than a request should, run on the
/// registry's own threads (not the HTTP pool) and polled by id.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "proto/json_text.h"
#include "proto/skinning_codec.h"

namespace deform::server {

struct JobRegistryOptions {
  /// Worker threads of large jobs. One by default: the jobs (BBW) already
  /// use every core.
  int workers = 1;
  /// Jobs whose cost (JobRegistry::submit) is at most this are small: they
  /// have worker threads of their own (`smallWorkers`), so that a small job
  /// never waits behind a large one (a 3,600 × 2 weight table behind a
  /// 390,625 × 256 one waited minutes). Measured in vertices × handles:
  /// 2M is about 100,000 vertices × 20 handles, tens of seconds at most.
  std::int64_t smallJobCost = 2'000'000;
  int smallWorkers = 1;
  /// Finished jobs kept for polling; the oldest are forgotten past this.
  std::size_t keepFinished = 1024;
};

/// What a poll sees of a job.
struct JobSnapshot {
  std::string id;
  /// Running covers queued jobs too (with progress 0).
  proto::JobStatus status = proto::JobStatus::Running;
  /// Fraction done, in [0, 1]; 1 once done.
  double progress = 0;
  /// The work's result (Done).
  proto::Json result;
  /// The error body {"error": {...}} of what the work threw (Failed).
  proto::Json error;
};

/// Two queues of jobs, small and large by their cost, each with its own
/// threads, first in first out within each.
///
/// Thread safety: every member function may be called concurrently.
class JobRegistry {
 public:
  /// Reports the fraction done, in [0, 1]; may be called from any thread.
  using Progress = std::function<void(double)>;
  /// The job itself: returns its result, or throws (the exception becomes the
  /// job's error through proto::describeError).
  using Work = std::function<proto::Json(const Progress&)>;

  explicit JobRegistry(JobRegistryOptions options = {});
  /// Drops the queued jobs and waits for the running ones to finish.
  ~JobRegistry();
  JobRegistry(const JobRegistry&) = delete;
  JobRegistry& operator=(const JobRegistry&) = delete;

  /// Queues `work`; returns its id: 128 random bits as 32 hex digits, after
  /// `prefix` and a "-" when there is one (a weights job carries its shape's
  /// id, so a load balancer that routes by shape finds the job's server).
  /// @param cost  the work's estimated cost (vertices × handles for weights);
  ///               it decides the job's queue (JobRegistryOptions::smallJobCost)
  std::string submit(Work work, const std::string& prefix = "", std::int64_t cost = 0);

  /// The job's state, or nothing for an unknown (or forgotten) id.
  std::optional<JobSnapshot> find(const std::string& id) const;

  /// Jobs submitted since construction.
  std::uint64_t submitted() const;
  /// Jobs waiting for a worker, and jobs being worked on. O(jobs kept).
  struct Load {
    std::size_t queued = 0, running = 0;
  };
  Load load() const;

 private:
  struct Job;
  void workerLoop(int lane);
  void finish(const std::shared_ptr<Job>& job);

  JobRegistryOptions options_;
  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable wake_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  /// Waiting jobs: [0] small, [1] large.
  std::deque<std::shared_ptr<Job>> queue_[2];
  std::deque<std::string> finishedOrder_;
  std::random_device random_;
  std::uint64_t submitted_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace deform::server

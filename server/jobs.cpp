#include "server/jobs.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cstdio>

#include "proto/errors.h"

namespace deform::server {

struct JobRegistry::Job {
  std::string id;
  Work work;
  /// Written by the work's progress reports, read by polls.
  std::atomic<double> progress{0};
  // Guarded by the registry's mutex:
  proto::JobStatus status = proto::JobStatus::Running;
  proto::Json result;
  proto::Json error;
};

JobRegistry::JobRegistry(JobRegistryOptions options) : options_(options) {
  for (int i = 0; i < std::max(1, options_.workers); ++i)
    workers_.emplace_back([this] { workerLoop(1); });
  for (int i = 0; i < std::max(1, options_.smallWorkers); ++i)
    workers_.emplace_back([this] { workerLoop(0); });
}

JobRegistry::~JobRegistry() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& worker : workers_) worker.join();
}

std::string JobRegistry::submit(Work work, const std::string& prefix, std::int64_t cost) {
  auto job = std::make_shared<Job>();
  job->work = std::move(work);
  {
    std::lock_guard lock(mutex_);
    do {
      job->id = prefix.empty() ? std::string() : prefix + "-";
      for (int i = 0; i < 4; ++i) {
        char word[9];
        std::snprintf(word, sizeof word, "%08x", static_cast<unsigned>(random_()));
        job->id += word;
      }
    } while (jobs_.count(job->id));
    jobs_.emplace(job->id, job);
    queue_[cost > options_.smallJobCost ? 1 : 0].push_back(job);
    ++submitted_;
  }
  wake_.notify_all();
  return job->id;
}

std::optional<JobSnapshot> JobRegistry::find(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  const Job& job = *it->second;
  return JobSnapshot{job.id, job.status, job.progress.load(), job.result, job.error};
}

std::uint64_t JobRegistry::submitted() const {
  std::lock_guard lock(mutex_);
  return submitted_;
}

void JobRegistry::workerLoop(int lane) {
  std::deque<std::shared_ptr<Job>>& queue = queue_[lane];
  while (true) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || !queue.empty(); });
      if (stopping_) return;
      job = std::move(queue.front());
      queue.pop_front();
    }
    finish(job);
  }
}

JobRegistry::Load JobRegistry::load() const {
  std::lock_guard lock(mutex_);
  Load load;
  load.queued = queue_[0].size() + queue_[1].size();
  std::size_t unfinished = 0;
  for (const auto& entry : jobs_) unfinished += entry.second->status == proto::JobStatus::Running;
  load.running = unfinished - std::min(unfinished, load.queued);
  return load;
}

void JobRegistry::finish(const std::shared_ptr<Job>& job) {
  // Progress only grows: reports may come from several threads of the work.
  const Progress progress = [job](double fraction) {
    fraction = std::clamp(fraction, 0.0, 1.0);
    double seen = job->progress.load();
    while (fraction > seen && !job->progress.compare_exchange_weak(seen, fraction)) {
    }
  };
  proto::Json result, error;
  bool failed = false;
  try {
    result = job->work(progress);
  } catch (...) {
    failed = true;
    const proto::ErrorReply reply = proto::describeError(std::current_exception());
    if (reply.status >= 500)
      spdlog::error("job {} failed: {}", job->id, proto::dumpJson(reply.body));
    error = reply.body;
  }
  job->work = nullptr;  // drops what the work held (a session, its mesh)

  std::lock_guard lock(mutex_);
  if (!failed) {
    job->status = proto::JobStatus::Done;
    job->result = std::move(result);
    job->progress = 1.0;
  } else {
    job->status = proto::JobStatus::Failed;
    job->error = std::move(error);
  }
  finishedOrder_.push_back(job->id);
  while (finishedOrder_.size() > options_.keepFinished) {
    jobs_.erase(finishedOrder_.front());
    finishedOrder_.pop_front();
  }
}

}  // namespace deform::server

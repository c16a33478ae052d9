#pragma once
/// The threads that run the handlers: `threads` workers behind a bounded
/// queue, and one probe thread of its own for /healthz and /metrics, so that
/// those answer while every worker is busy.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/http/heap_trimmer.h"
#include "server/http/message.h"
#include "server/http/router.h"
#include "server/http/server.h"

namespace deform::server::http {

/// A complete request for a worker.
struct Job {
  int fd = -1;
  std::uint64_t connection = 0;
  Request request;
  /// Kept for the log line: the request itself is moved into the router.
  std::string method, path;
  bool keepAlive = true, http10 = false, headOnly = false, multipart = false;
  /// The end of the request's head, and when it was queued.
  Clock::time_point start, queuedAt;
};

/// A serialized response from a worker, for the reactor to write.
struct Done {
  int fd = -1;
  std::uint64_t connection = 0;
  std::string head, body;
  bool close = false;
};

/// GET/HEAD /healthz and /metrics: served by the probe thread, and never
/// turned away for a full queue.
bool isProbe(const std::string& method, const std::string& path);

/// The workers and the probe thread, with their queues. A job is served by
/// the router (a multipart/form-data body split into parts first), logged,
/// serialized and handed to `deliver` on the thread that served it.
class WorkerPool {
 public:
  using Deliver = std::function<void(Done)>;

  /// All references must outlive the pool.
  WorkerPool(const Router& router, const HttpServerOptions& options, HttpQueueStats& stats,
             HeapTrimmer& trimmer, Deliver deliver);
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Starts options.threads workers and the probe thread.
  void start();
  /// Lets the threads serve what is still queued, then joins them.
  void stop();

  /// Whether the work queue holds options.maxQueued requests.
  bool queueFull() const;
  /// Queues a job, a probe on the probe thread's queue; false when that
  /// queue is full (the job is dropped).
  bool submit(Job job);
  /// Empties the work queue (not the probes'), for answers by the caller.
  std::deque<Job> takeQueued();

  /// 503 overloaded with Retry-After, saying why and the pool's size.
  Response overloaded(const std::string& reason) const;
  /// 503 shutting_down with Retry-After.
  static Response shuttingDown();

 private:
  /// An idle queue worker's own signal. The worker that went idle last is
  /// the one woken for the next job, so that a drag's requests, one after
  /// another, keep landing on one warm thread and its OpenMP team (round
  /// robin over 32 workers made a 9,850-vertex ARAP solve 17–23% slower).
  struct Idle {
    std::condition_variable wake;
    bool woken = false;
  };
  /// A thread's loop over `jobs`: the queue (signal null), or the probes.
  void work(std::deque<Job>& jobs, std::condition_variable* signal);
  Done serve(Job job, bool fromQueue);

  const Router& router_;
  const HttpServerOptions& options_;
  HttpQueueStats& stats_;
  HeapTrimmer& trimmer_;
  Deliver deliver_;

  std::vector<std::thread> workers_;
  std::thread prober_;
  // Shared with the threads, under mutex_.
  mutable std::mutex mutex_;
  std::condition_variable probeWake_;
  std::vector<Idle*> idle_;  // idle queue workers, the latest last
  std::deque<Job> queue_, probes_;
  bool stopping_ = false;
};

}  // namespace deform::server::http

#include "server/http/workers.h"

#include <exception>
#include <utility>

#include "proto/errors.h"
#include "server/multipart.h"

namespace deform::server::http {

bool isProbe(const std::string& method, const std::string& path) {
  return (method == "GET" || method == "HEAD") && (path == "/healthz" || path == "/metrics");
}

WorkerPool::WorkerPool(const Router& router, const HttpServerOptions& options,
                       HttpQueueStats& stats, HeapTrimmer& trimmer, Deliver deliver)
    : router_(router),
      options_(options),
      stats_(stats),
      trimmer_(trimmer),
      deliver_(std::move(deliver)) {}

void WorkerPool::start() {
  for (int i = 0; i < options_.threads; ++i)
    workers_.emplace_back([this] { work(queue_, nullptr); });
  prober_ = std::thread([this] { work(probes_, &probeWake_); });
}

void WorkerPool::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    for (Idle* worker : idle_) {
      worker->woken = true;
      worker->wake.notify_one();
    }
    idle_.clear();
  }
  probeWake_.notify_all();
  for (std::thread& worker : workers_) worker.join();
  workers_.clear();
  prober_.join();
}

bool WorkerPool::queueFull() const {
  std::lock_guard lock(mutex_);
  return queue_.size() >= options_.maxQueued;
}

bool WorkerPool::submit(Job job) {
  const bool probe = isProbe(job.method, job.path);
  {
    std::lock_guard lock(mutex_);
    std::deque<Job>& target = probe ? probes_ : queue_;
    if (target.size() >= options_.maxQueued) return false;
    target.push_back(std::move(job));
    if (!probe) {
      stats_.queued = queue_.size();
      if (!idle_.empty()) {
        Idle* worker = idle_.back();
        idle_.pop_back();
        worker->woken = true;
        worker->wake.notify_one();
      }
    }
  }
  if (probe) probeWake_.notify_one();
  return true;
}

std::deque<Job> WorkerPool::takeQueued() {
  std::deque<Job> taken;
  std::lock_guard lock(mutex_);
  taken.swap(queue_);
  stats_.queued = 0;
  return taken;
}

Response WorkerPool::overloaded(const std::string& reason) const {
  Response response =
      errorAnswer(503, "overloaded",
                  reason + " (" + std::to_string(options_.threads) + " workers, at most " +
                      std::to_string(options_.maxQueued) + " waiting); retry after 1 s");
  response.headers.emplace_back("Retry-After", "1");
  return response;
}

Response WorkerPool::shuttingDown() {
  Response response = errorAnswer(503, "shutting_down",
                                  "the server is shutting down; retry after 1 s (another "
                                  "replica, or after its restart)");
  response.headers.emplace_back("Retry-After", "1");
  return response;
}

void WorkerPool::work(std::deque<Job>& jobs, std::condition_variable* signal) {
  const bool isQueue = signal == nullptr;
  Idle self;
  while (true) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      if (isQueue) {
        // A job queued while this worker was busy is taken at once; else it
        // waits, last on the idle stack, until a job or the stop wakes it
        // (a job another worker took first leaves it to wait again).
        while (!stopping_ && jobs.empty()) {
          self.woken = false;
          idle_.push_back(&self);
          self.wake.wait(lock, [&] { return self.woken; });
        }
      } else {
        signal->wait(lock, [&] { return stopping_ || !jobs.empty(); });
      }
      if (jobs.empty()) return;
      job = std::move(jobs.front());
      jobs.pop_front();
      if (isQueue) stats_.queued = jobs.size();
    }
    const bool largeRequest = job.request.body.size() >= kTrimAfterBytes;
    Done done;
    {
      const HeapTrimmer::Busy busy(trimmer_);
      done = serve(std::move(job), isQueue);
    }
    if (largeRequest) trimmer_.request();
    deliver_(std::move(done));
  }
}

Done WorkerPool::serve(Job job, bool fromQueue) {
  Response response;
  bool close = !job.keepAlive;
  if (fromQueue && Clock::now() - job.queuedAt > options_.maxQueueWait) {
    ++stats_.rejected;
    response = overloaded("the request waited too long for a worker");
    close = true;
  } else {
    try {
      if (job.multipart) {
        job.request.parts = parseMultipart(job.request.header("Content-Type"), job.request.body);
        job.request.body.clear();
      }
      response = router_.handle(std::move(job.request));
    } catch (const MultipartError& e) {
      response = errorResponse(std::make_exception_ptr(proto::ApiError(
          400, "invalid_field", std::string("malformed multipart/form-data body: ") + e.what())));
    } catch (...) {
      response = errorResponse(std::current_exception());
    }
  }
  logRequest(job.method, job.path, response.status, job.start);
  Done done;
  done.fd = job.fd;
  done.connection = job.connection;
  done.close = close;
  done.head = serializeHead(response, close, job.http10);
  if (!job.headOnly && !bodiless(response)) done.body = std::move(response.body);
  return done;
}

}  // namespace deform::server::http

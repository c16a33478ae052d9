#include "server/http.h"

#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "proto/errors.h"
#include "proto/json_text.h"

// Last: cpp-httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen
// headers included after it.
#include <httplib.h>

namespace deform::server {

bool CaseInsensitiveLess::operator()(const std::string& a, const std::string& b) const {
  return std::lexicographical_compare(a.begin(), a.end(), b.begin(), b.end(), [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) <
           std::tolower(static_cast<unsigned char>(y));
  });
}

std::string Request::header(const std::string& name) const {
  const auto it = headers.find(name);
  return it == headers.end() ? std::string() : it->second;
}

std::optional<std::string> Request::queryParam(const std::string& name) const {
  const auto it = query.find(name);
  if (it == query.end()) return std::nullopt;
  return it->second;
}

std::string Request::pathParam(const std::string& name) const {
  const auto it = pathParams.find(name);
  return it == pathParams.end() ? std::string() : it->second;
}

Response jsonResponse(int status, std::string body) {
  Response response;
  response.status = status;
  response.contentType = "application/json";
  response.body = std::move(body);
  return response;
}

Response errorResponse(std::exception_ptr error) {
  proto::ErrorReply reply = proto::describeError(error);
  if (reply.status >= 500) spdlog::error("internal error: {}", proto::dumpJson(reply.body));
  return jsonResponse(reply.status,
                      reply.body.is_null() ? std::string() : proto::dumpJson(reply.body));
}

// ------------------------------------------------------------------ Router

namespace {

/// "/v1/shapes/abc" → {"v1", "shapes", "abc"}; "/" → {""}. Empty segments
/// are kept, so "/v1/shapes/" does not match "/v1/shapes".
std::vector<std::string> splitPath(const std::string& path) {
  std::vector<std::string> segments;
  std::size_t begin = path.empty() || path.front() != '/' ? 0 : 1;
  while (true) {
    const std::size_t end = path.find('/', begin);
    segments.push_back(
        path.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    if (end == std::string::npos) break;
    begin = end + 1;
  }
  return segments;
}

/// A pattern segment "{name}" or "{name}suffix" ("{j}.png"): the name and
/// the literal suffix; nothing for a literal segment.
std::optional<std::pair<std::string, std::string>> parameterOf(const std::string& segment) {
  if (segment.size() < 3 || segment.front() != '{') return std::nullopt;
  const std::size_t close = segment.find('}');
  if (close == std::string::npos || close < 2) return std::nullopt;
  return std::make_pair(segment.substr(1, close - 1), segment.substr(close + 1));
}

bool matchRoute(const std::vector<std::string>& pattern, const std::vector<std::string>& path,
                std::map<std::string, std::string>& params) {
  if (pattern.size() != path.size()) return false;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (const auto parameter = parameterOf(pattern[i])) {
      const auto& [name, suffix] = *parameter;
      const std::string& segment = path[i];
      if (segment.size() <= suffix.size() ||
          segment.compare(segment.size() - suffix.size(), suffix.size(), suffix) != 0)
        return false;
      params[name] = segment.substr(0, segment.size() - suffix.size());
    } else if (pattern[i] != path[i]) {
      return false;
    }
  }
  return true;
}

}  // namespace

void Router::add(std::string method, const std::string& pattern, Handler handler) {
  routes_.push_back({std::move(method), splitPath(pattern), std::move(handler), pattern});
}

void Router::setFallback(Handler handler) { fallback_ = std::move(handler); }

void Router::setMiddleware(Middleware middleware) { middleware_ = std::move(middleware); }

Response Router::handle(Request request) const {
  if (!middleware_) return route(std::move(request));
  try {
    return middleware_(request, [this](const Request& r) { return route(r); });
  } catch (...) {
    return errorResponse(std::current_exception());
  }
}

Response Router::route(Request request) const {
  try {
    const std::vector<std::string> segments = splitPath(request.path);
    const std::string method = request.method == "HEAD" ? "GET" : request.method;
    std::string allowed;
    for (const Route& route : routes_) {
      std::map<std::string, std::string> params;
      if (!matchRoute(route.segments, segments, params)) continue;
      if (route.method == method) {
        request.pathParams = std::move(params);
        Response response = route.handler(request);
        response.route = route.pattern;
        return response;
      }
      if (allowed.find(route.method) == std::string::npos)
        allowed += (allowed.empty() ? "" : ", ") + route.method;
    }
    if (!allowed.empty()) {
      Response response = errorResponse(std::make_exception_ptr(proto::ApiError(
          405, "method_not_allowed",
          request.method + " is not allowed on " + request.path + "; allowed: " + allowed)));
      response.headers.emplace_back("Allow", allowed);
      return response;
    }
    if (fallback_ && method == "GET") {
      Response response = fallback_(request);
      response.route = "static";
      return response;
    }
    throw proto::notFound("no such path: " + request.path);
  } catch (...) {
    Response response = errorResponse(std::current_exception());
    response.route = matchedPattern(request);
    return response;
  }
}

std::string Router::matchedPattern(const Request& request) const {
  const std::vector<std::string> segments = splitPath(request.path);
  for (const Route& route : routes_) {
    std::map<std::string, std::string> params;
    if (matchRoute(route.segments, segments, params)) return route.pattern;
  }
  return request.method == "GET" || request.method == "HEAD" ? "static" : "unmatched";
}

// -------------------------------------------------------------- HttpServer

namespace {

// Start of the request being processed on this worker thread: httplib runs a
// request from routing to logging on one thread, and offers no other place to
// keep per-request state.
thread_local std::optional<std::chrono::steady_clock::time_point> requestStart;

// Why the connection this thread is serving is to be turned away (null: it
// is not): set by BoundedQueue around the connection's work.
thread_local const char* rejection = nullptr;

/// httplib's thread pool with a bound: connections past `maxQueued` waiting
/// ones, or that waited longer than `maxWait`, are served by a separate
/// thread in rejecting mode (answered 503 at once). httplib 0.11's queue
/// interface cannot refuse a connection, so it is answered instead.
class BoundedQueue final : public httplib::TaskQueue {
 public:
  BoundedQueue(int workers, std::size_t maxQueued, std::chrono::milliseconds maxWait,
               HttpQueueStats& stats)
      : maxQueued_(maxQueued), maxWait_(maxWait), stats_(stats) {
    for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { work(); });
    threads_.emplace_back([this] { reject(); });
  }

  void enqueue(std::function<void()> fn) override {
    std::lock_guard lock(mutex_);
    if (!draining_ && waiting_.size() < maxQueued_) {
      waiting_.push_back({std::move(fn), std::chrono::steady_clock::now()});
      stats_.queued = waiting_.size();
      wake_.notify_one();
    } else {
      overflow_.push_back({std::move(fn), draining_ ? kShuttingDown : kQueueFull});
      wakeRejecter_.notify_one();
    }
  }

  /// Turns away the connections waiting for a worker, and those accepted
  /// from now on, then waits (at most `timeout`) until they are answered.
  /// The ones being served finish.
  void drain(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    draining_ = true;
    for (Waiting& waiting : waiting_) overflow_.push_back({std::move(waiting.fn), kShuttingDown});
    waiting_.clear();
    stats_.queued = 0;
    wakeRejecter_.notify_one();
    drained_.wait_for(lock, timeout, [this] { return overflow_.empty() && !rejecting_; });
  }

  static constexpr const char* kQueueFull = "the server's work queue is full";
  static constexpr const char* kShuttingDown = "the server is shutting down";

  /// Serves what is queued, then joins.
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    wakeRejecter_.notify_all();
    for (std::thread& thread : threads_) thread.join();
  }

 private:
  struct Waiting {
    std::function<void()> fn;
    std::chrono::steady_clock::time_point since;
  };
  struct Rejected {
    std::function<void()> fn;
    const char* reason = nullptr;
  };

  void work() {
    while (true) {
      Waiting next;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [this] { return stopping_ || !waiting_.empty(); });
        if (waiting_.empty()) return;
        next = std::move(waiting_.front());
        waiting_.pop_front();
        stats_.queued = waiting_.size();
      }
      if (std::chrono::steady_clock::now() - next.since > maxWait_)
        rejection = "the request waited too long for a worker";
      next.fn();
      rejection = nullptr;
    }
  }

  void reject() {
    while (true) {
      Rejected next;
      {
        std::unique_lock lock(mutex_);
        rejecting_ = false;
        drained_.notify_all();
        wakeRejecter_.wait(lock, [this] { return stopping_ || !overflow_.empty(); });
        if (overflow_.empty()) return;
        next = std::move(overflow_.front());
        overflow_.pop_front();
        rejecting_ = true;
      }
      rejection = next.reason;
      next.fn();
    }
  }

  const std::size_t maxQueued_;
  const std::chrono::milliseconds maxWait_;
  HttpQueueStats& stats_;
  std::mutex mutex_;
  std::condition_variable wake_, wakeRejecter_, drained_;
  std::deque<Waiting> waiting_;
  std::deque<Rejected> overflow_;
  bool stopping_ = false, draining_ = false, rejecting_ = false;
  std::vector<std::thread> threads_;
};

Request fromHttplib(httplib::Request& in) {
  Request request;
  request.method = in.method;
  request.path = in.path;
  request.query.insert(in.params.begin(), in.params.end());
  for (const auto& [name, value] : in.headers) request.headers.emplace(name, value);
  // The body can be hundreds of MiB; httplib does not read it after the handler.
  request.body = std::move(in.body);
  for (auto& [name, file] : in.files)
    request.parts.push_back({name, file.filename, file.content_type, std::move(file.content)});
  return request;
}

void toHttplib(Response&& out, httplib::Response& res) {
  res.status = out.status;
  for (auto& [name, value] : out.headers) res.set_header(name, value);
  if (!out.contentType.empty()) res.set_header("Content-Type", out.contentType);
  res.body = std::move(out.body);
}

const char* errorCodeFor(int status) {
  switch (status) {
    case 413:
      return "payload_too_large";
    case 404:
      return "not_found";
    case 405:
      return "method_not_allowed";
    case 415:
      return "unsupported_media_type";
    default:
      return status >= 500 ? "internal" : "invalid_field";
  }
}

}  // namespace

struct HttpServer::Impl {
  httplib::Server server;
  std::thread thread;
  std::atomic<bool> listenReturned{false};
  /// The listening socket, seen when httplib sets its options.
  int listenSocket = -1;
  /// The task queue httplib made (it owns it), while it listens.
  std::atomic<BoundedQueue*> queue{nullptr};
};

HttpServer::HttpServer(const Router& router, HttpServerOptions options)
    : impl_(std::make_unique<Impl>()), options_(std::move(options)) {
  httplib::Server& server = impl_->server;
  const int threads = std::max(1, options_.threads);
  server.new_task_queue = [this, threads] {
    auto* queue = new BoundedQueue(threads, options_.maxQueued, options_.maxQueueWait, stats_);
    impl_->queue = queue;
    return queue;
  };
  server.set_payload_max_length(options_.maxBodyBytes);
  const auto io = static_cast<time_t>(options_.ioTimeout.count());
  server.set_read_timeout(io, 0);
  server.set_write_timeout(io, 0);
  server.set_keep_alive_timeout(options_.keepAlive.count());
  // A connection serves at most this many requests, then its worker moves on
  // to the next waiting connection; more would starve those (with 32
  // clients on 8 workers, 100 left some waiting past --queue-wait).
  server.set_keep_alive_max_count(5);
  // Instead of httplib's defaults, SO_REUSEADDR alone: with SO_REUSEPORT a
  // second server started on a port in use would silently share it.
  server.set_socket_options([impl = impl_.get()](int socket) {
    const int yes = 1;
    ::setsockopt(socket, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    impl->listenSocket = socket;
  });
  // Small replies on kept-alive connections would otherwise wait for the
  // client's delayed ACK (Nagle): about 40 ms per call.
  server.set_tcp_nodelay(true);

  server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    requestStart = std::chrono::steady_clock::now();
    // Turned away before the body is read; the cheap probes are still answered.
    if (rejection && req.path != "/healthz" && req.path != "/metrics") {
      ++stats_.rejected;
      res.status = 503;
      res.set_header("Retry-After", "1");
      res.set_header("Content-Type", "application/json");
      const bool stopping = rejection == BoundedQueue::kShuttingDown;
      res.body = proto::dumpJson(
          stopping ? proto::errorBody("shutting_down", "the server is shutting down; retry after "
                                                       "1 s (another replica, or after its restart)")
                   : proto::errorBody("overloaded",
                                      std::string(rejection) + " (" +
                                          std::to_string(options_.threads) + " workers, at most " +
                                          std::to_string(options_.maxQueued) +
                                          " waiting); retry after 1 s"));
      // The body was not read: the connection cannot carry another request.
      const_cast<httplib::Request&>(req).set_header("Connection", "close");
      return httplib::Server::HandlerResponse::Handled;
    }
    // A request with neither Content-Length nor Transfer-Encoding has no body
    // (RFC 9112 §6.3), but httplib 0.11 reads a POST/PUT/PATCH body until the
    // connection closes, stalling `curl -X POST` for the read timeout. Saying
    // so explicitly makes it read nothing.
    if (!req.has_header("Content-Length") && !req.has_header("Transfer-Encoding"))
      const_cast<httplib::Request&>(req).set_header("Content-Length", "0");
    return httplib::Server::HandlerResponse::Unhandled;
  });

  const auto dispatch = [&router](const httplib::Request& req, httplib::Response& res) {
    try {
      // httplib owns a non-const Request and hands it out as const only by
      // convention; taking its body avoids copying large uploads.
      toHttplib(router.handle(fromHttplib(const_cast<httplib::Request&>(req))), res);
    } catch (...) {
      toHttplib(errorResponse(std::current_exception()), res);
    }
  };
  server.Get(".*", dispatch);
  server.Post(".*", dispatch);
  server.Put(".*", dispatch);
  server.Patch(".*", dispatch);
  server.Delete(".*", dispatch);
  server.Options(".*", dispatch);

  // Errors httplib produces itself (413 past the body limit, 400 on a broken
  // request line) arrive here with an empty body; ours already have one.
  // Wrapped explicitly: a lambda returning HandlerResponse also converts to the
  // void-returning overload.
  server.set_error_handler(
      httplib::Server::HandlerWithResponse([](const httplib::Request&, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        const std::string message =
            res.status == 413
                ? "the request body exceeds the size limit"
                : "the request could not be processed (HTTP " + std::to_string(res.status) + ")";
        res.body = proto::dumpJson(proto::errorBody(errorCodeFor(res.status), message));
        res.set_header("Content-Type", "application/json");
        return httplib::Server::HandlerResponse::Handled;
      }));
  server.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr error) {
        toHttplib(errorResponse(error), res);
      });

  server.set_logger([](const httplib::Request& req, const httplib::Response& res) {
    double ms = 0;
    if (requestStart) {
      ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                     *requestStart)
               .count();
      requestStart.reset();
    }
    spdlog::info("{} {} {} {:.1f} ms", req.method, req.path, res.status, ms);
  });
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::start() {
  httplib::Server& server = impl_->server;
  if (options_.port == 0) {
    port_ = server.bind_to_any_port(options_.host);
  } else {
    port_ = server.bind_to_port(options_.host, options_.port) ? options_.port : -1;
  }
  if (port_ < 0)
    throw std::runtime_error("cannot listen on " + options_.host + ":" +
                             std::to_string(options_.port));
  // httplib listens with a backlog of 5: a burst of new connections (32
  // clients at once) overflowed it, and the kernel dropped some before the
  // queue could serve or refuse them. listen() again raises it.
  if (impl_->listenSocket >= 0) ::listen(impl_->listenSocket, SOMAXCONN);
  impl_->thread = std::thread([this] {
    impl_->server.listen_after_bind();
    impl_->listenReturned = true;
  });
  // httplib 0.11 has no wait_until_ready().
  while (!server.is_running() && !impl_->listenReturned)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (!server.is_running()) {
    impl_->thread.join();
    throw std::runtime_error("the HTTP server failed to start");
  }
}

void HttpServer::stop() {
  if (!impl_->thread.joinable()) return;
  // httplib's stop() closes the connections still waiting for a worker
  // unanswered; they are answered 503 first, while the listener still runs.
  if (BoundedQueue* queue = impl_->queue) queue->drain(std::chrono::seconds(5));
  impl_->server.stop();
  impl_->thread.join();
  impl_->queue = nullptr;
}

}  // namespace deform::server

#include "server/http.h"

#include <malloc.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <unordered_map>

#include "proto/errors.h"
#include "proto/json_text.h"
#include "server/http_parser.h"
#include "server/multipart.h"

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

using Clock = std::chrono::steady_clock;

/// After a response that closes the connection, unread request bytes are
/// read and dropped for this long before the socket is closed: closing with
/// unread data sends a reset, which can destroy the response in flight
/// before the client reads it (a 413 to an upload still being sent).
constexpr std::chrono::seconds kLingerTime{2};
/// How often the reactor checks deadlines.
constexpr std::chrono::milliseconds kSweepInterval{100};
/// Bytes read per recv call, and at most per connection per wake-up, so
/// that one fast upload cannot starve the other connections.
constexpr std::size_t kReadChunk = 64 * 1024;
constexpr std::size_t kReadsPerWakeUp = 16;
/// After a request or response body at least this large is freed, the heap
/// is trimmed: glibc keeps freed memory inside its arenas (a parsed 8 MB mesh
/// leaves hundreds of MB of small free blocks), and only malloc_trim hands
/// the free pages in the middle of a heap back.
constexpr std::size_t kTrimAfterBytes = std::size_t{1} << 20;
/// Trims run at most this often; requests in between share the next one.
constexpr std::chrono::milliseconds kTrimPause{200};

/// Returns free heap memory to the system on a thread of its own: a trim
/// takes 10–90 ms on a heap of a few hundred MB, which neither the reactor
/// nor a worker should spend.
class HeapTrimmer {
 public:
  HeapTrimmer() : thread_([this] { loop(); }) {}
  ~HeapTrimmer() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  HeapTrimmer(const HeapTrimmer&) = delete;
  HeapTrimmer& operator=(const HeapTrimmer&) = delete;

  /// Asks for a trim soon.
  void request() {
    {
      std::lock_guard lock(mutex_);
      wanted_ = true;
    }
    wake_.notify_one();
  }

 private:
  void loop() {
    std::unique_lock lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return wanted_ || stop_; });
      if (stop_) return;
      wanted_ = false;
      lock.unlock();
      ::malloc_trim(0);
      lock.lock();
      wake_.wait_for(lock, kTrimPause, [this] { return stop_; });
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  bool wanted_ = false, stop_ = false;
  std::thread thread_;
};

const char* reasonPhrase(int status) {
  switch (status) {
    case 100:
      return "Continue";
    case 200:
      return "OK";
    case 201:
      return "Created";
    case 202:
      return "Accepted";
    case 204:
      return "No Content";
    case 301:
      return "Moved Permanently";
    case 302:
      return "Found";
    case 304:
      return "Not Modified";
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 413:
      return "Content Too Large";
    case 414:
      return "URI Too Long";
    case 415:
      return "Unsupported Media Type";
    case 417:
      return "Expectation Failed";
    case 422:
      return "Unprocessable Content";
    case 429:
      return "Too Many Requests";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    default:
      return status < 300 ? "OK" : status < 500 ? "Client Error" : "Server Error";
  }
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

bool sameName(const std::string& a, const char* b) {
  const std::size_t n = std::strlen(b);
  return a.size() == n && std::equal(a.begin(), a.end(), b, [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

bool hasLineBreak(const std::string& text) {
  return text.find_first_of("\r\n") != std::string::npos;
}

/// Statuses whose responses have no body (RFC 9110 §6.4.1).
bool bodiless(const Response& response) {
  return response.status < 200 || response.status == 204 || response.status == 304;
}

/// A response's status line and fields. The body is sent unless the
/// request was HEAD or the status has none (1xx, 204, 304).
std::string serializeHead(const Response& response, bool close, bool http10) {
  std::string head =
      "HTTP/1.1 " + std::to_string(response.status) + " " + reasonPhrase(response.status) + "\r\n";
  if (!response.contentType.empty() && !hasLineBreak(response.contentType))
    head += "Content-Type: " + response.contentType + "\r\n";
  for (const auto& [name, value] : response.headers) {
    // Framing is the server's; a field with a line break would split the head.
    if (sameName(name, "Content-Length") || sameName(name, "Transfer-Encoding") ||
        sameName(name, "Connection") ||
        (sameName(name, "Content-Type") && !response.contentType.empty()) || hasLineBreak(name) ||
        hasLineBreak(value) || name.empty())
      continue;
    head += name + ": " + value + "\r\n";
  }
  if (!bodiless(response))
    head += "Content-Length: " + std::to_string(response.body.size()) + "\r\n";
  if (close) {
    head += "Connection: close\r\n";
  } else if (http10) {
    head += "Connection: keep-alive\r\n";
  }
  head += "\r\n";
  return head;
}

Response errorAnswer(int status, const std::string& code, const std::string& message) {
  return jsonResponse(status, proto::dumpJson(proto::errorBody(code, message)));
}

bool isProbe(const std::string& method, const std::string& path) {
  return (method == "GET" || method == "HEAD") && (path == "/healthz" || path == "/metrics");
}

/// Raises the soft limit of open files to the hard one, so that thousands
/// of connections fit (the soft limit is often 1024).
void raiseOpenFileLimit() {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= limit.rlim_max) return;
  limit.rlim_cur = limit.rlim_max;
  if (::setrlimit(RLIMIT_NOFILE, &limit) != 0)
    spdlog::warn("cannot raise the open file limit: {}", std::strerror(errno));
}

void logRequest(const std::string& method, const std::string& path, int status,
                Clock::time_point since) {
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - since).count();
  spdlog::info("{} {} {} {:.1f} ms", method.empty() ? "-" : method, path.empty() ? "-" : path,
               status, ms);
}

}  // namespace

struct HttpServer::Impl {
  Impl(const Router& router, const HttpServerOptions& options, HttpQueueStats& stats)
      : router(router), options(options), stats(stats) {
    limits.maxHeadBytes = options.maxHeaderBytes;
    limits.maxHeaderFields = options.maxHeaderFields;
    limits.maxBodyBytes = options.maxBodyBytes;
  }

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

  struct Connection {
    enum class Phase {
      /// Reading a request (or waiting for one).
      Reading,
      /// A complete request is queued or being served; nothing is read.
      Busy,
      /// Writing a response.
      Writing,
      /// The response is written and the write side shut down; unread
      /// bytes are drained until the client closes or kLingerTime passes.
      Lingering,
      /// Closed; removed at the end of the reactor's iteration.
      Closed,
    };

    Connection(int fd, std::uint64_t id, const http::ParserLimits& limits, Clock::time_point now)
        : fd(fd), id(id), parser(limits), idleSince(now), headStart(now) {}

    int fd;
    std::uint64_t id;
    Phase phase = Phase::Reading;
    http::RequestParser parser;
    /// Bytes read but not parsed yet: a pipelined request behind the one
    /// being served.
    std::string in;
    std::deque<std::string> out;
    std::size_t outOffset = 0;
    std::uint32_t events = 0;
    bool peerClosed = false, closeAfterWrite = false, headHandled = false;
    bool firstRequest = true;
    Clock::time_point idleSince, headStart, bodyStart, lastWrite, lingerSince;
    /// The current request, for the log line.
    std::string method, path;
  };

  // ------------------------------------------------------------ workers

  /// A worker's loop over `jobs` (the queue, or the probes).
  void work(std::deque<Job>& jobs, std::condition_variable& signal, bool isQueue) {
    while (true) {
      Job job;
      {
        std::unique_lock lock(mutex);
        signal.wait(lock, [&] { return stopping || !jobs.empty(); });
        if (jobs.empty()) return;
        job = std::move(jobs.front());
        jobs.pop_front();
        if (isQueue) stats.queued = jobs.size();
      }
      const bool largeRequest = job.request.body.size() >= kTrimAfterBytes;
      Done done = serve(std::move(job), isQueue);
      if (largeRequest) trimmer.request();
      complete(std::move(done));
    }
  }

  Done serve(Job job, bool fromQueue) {
    Response response;
    bool close = !job.keepAlive;
    if (fromQueue && Clock::now() - job.queuedAt > options.maxQueueWait) {
      ++stats.rejected;
      response = overloaded("the request waited too long for a worker");
      close = true;
    } else {
      try {
        if (job.multipart) {
          job.request.parts = parseMultipart(job.request.header("Content-Type"), job.request.body);
          job.request.body.clear();
        }
        response = router.handle(std::move(job.request));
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

  void complete(Done done) {
    {
      std::lock_guard lock(doneMutex);
      finished.push_back(std::move(done));
    }
    wakeReactor();
  }

  void wakeReactor() {
    const std::uint64_t one = 1;
    while (::write(wakeFd, &one, sizeof one) < 0 && errno == EINTR) {
    }
  }

  Response overloaded(const std::string& reason) const {
    Response response =
        errorAnswer(503, "overloaded",
                    reason + " (" + std::to_string(options.threads) + " workers, at most " +
                        std::to_string(options.maxQueued) + " waiting); retry after 1 s");
    response.headers.emplace_back("Retry-After", "1");
    return response;
  }

  static Response shuttingDown() {
    Response response = errorAnswer(503, "shutting_down",
                                    "the server is shutting down; retry after 1 s (another "
                                    "replica, or after its restart)");
    response.headers.emplace_back("Retry-After", "1");
    return response;
  }

  // ------------------------------------------------------------ reactor

  void run() {
    std::array<epoll_event, 256> events;
    Clock::time_point nextSweep = Clock::now() + kSweepInterval;
    while (true) {
      const int n = ::epoll_wait(epollFd, events.data(), static_cast<int>(events.size()),
                                 static_cast<int>(kSweepInterval.count()));
      if (n < 0 && errno != EINTR) {
        spdlog::error("epoll_wait: {}", std::strerror(errno));
        break;
      }
      for (int i = 0; i < n; ++i) {
        const int fd = events[i].data.fd;
        if (fd == listenFd) {
          acceptAll();
        } else if (fd == wakeFd) {
          std::uint64_t count;
          (void)!::read(wakeFd, &count, sizeof count);
        } else {
          const auto it = connections.find(fd);
          if (it != connections.end()) onEvent(*it->second, events[i].events);
        }
      }
      takeFinished();
      if (stopRequested && !draining) beginDrain();
      const Clock::time_point now = Clock::now();
      if (now >= nextSweep) {
        sweep(now);
        nextSweep = now + kSweepInterval;
      }
      reap();
      if (draining && connections.empty()) break;
    }
  }

  void acceptAll() {
    for (int k = 0; k < 256; ++k) {
      const int fd = ::accept4(listenFd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
          // Out of descriptors: stop accepting for a sweep instead of
          // spinning on a listener that stays readable.
          if (!acceptPaused) {
            spdlog::warn("accept: {}; pausing for {} ms", std::strerror(errno),
                         kSweepInterval.count());
            setEvents(listenFd, 0);
            acceptPaused = true;
          }
        }
        return;
      }
      const int yes = 1;
      // Small replies on kept-alive connections would otherwise wait for the
      // client's delayed ACK (Nagle): about 40 ms per call.
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
      if (connections.size() >= options.maxConnections) {
        const Response refused = overloaded(
            "the server has " + std::to_string(options.maxConnections) + " connections open");
        const std::string text = serializeHead(refused, true, false) + refused.body;
        (void)!::send(fd, text.data(), text.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ++stats.rejected;
        ::close(fd);
        continue;
      }
      auto connection = std::make_unique<Connection>(fd, ++nextId, limits, Clock::now());
      epoll_event event{};
      event.events = EPOLLIN;
      event.data.fd = fd;
      if (::epoll_ctl(epollFd, EPOLL_CTL_ADD, fd, &event) != 0) {
        ::close(fd);
        continue;
      }
      connection->events = EPOLLIN;
      connections.emplace(fd, std::move(connection));
    }
  }

  void onEvent(Connection& c, std::uint32_t events) {
    if (events & (EPOLLERR | EPOLLHUP)) {
      markClosed(c);
      return;
    }
    if (events & EPOLLOUT) flush(c);
    if ((events & EPOLLIN) && c.phase != Connection::Phase::Closed) onReadable(c);
  }

  void onReadable(Connection& c) {
    for (std::size_t k = 0; k < kReadsPerWakeUp; ++k) {
      if (c.phase != Connection::Phase::Reading && c.phase != Connection::Phase::Lingering) break;
      const ssize_t r = ::recv(c.fd, readBuffer.data(), readBuffer.size(), 0);
      if (r > 0) {
        if (c.phase == Connection::Phase::Lingering) continue;  // dropped
        consume(c, std::string_view(readBuffer.data(), static_cast<std::size_t>(r)));
        continue;
      }
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
      // The client closed its side (or the connection broke). A request
      // read whole was dispatched before this; a partial one cannot end.
      c.peerClosed = true;
      markClosed(c);
      return;
    }
    updateEvents(c);
  }

  void consume(Connection& c, std::string_view data) {
    if (c.in.empty()) {
      const std::size_t used = process(c, data);
      // The start of the next request, read with this one's end.
      if (used < data.size() && c.phase == Connection::Phase::Busy)
        c.in.append(data.data() + used, data.size() - used);
    } else {
      c.in.append(data);
      c.in.erase(0, process(c, c.in));
    }
  }

  /// Parses what `data` holds of the current request and acts on it;
  /// returns the bytes consumed (the rest belongs to a later request).
  std::size_t process(Connection& c, std::string_view data) {
    std::size_t used = 0;
    while (c.phase == Connection::Phase::Reading) {
      const bool wasStarted = c.parser.started();
      used += c.parser.feed(data.substr(used));
      const Clock::time_point now = Clock::now();
      // The head deadline counts from the accept for a connection's first
      // request, from its first byte for later ones.
      if (!wasStarted && c.parser.started() && !c.firstRequest) c.headStart = now;
      const http::RequestParser::State state = c.parser.state();
      if (state == http::RequestParser::State::Failed) {
        const http::ParseError& error = c.parser.error();
        refuse(c, error.status, error.message);
        break;
      }
      if (state != http::RequestParser::State::Head && !c.headHandled) {
        c.headHandled = true;
        c.bodyStart = now;
        if (!admit(c)) break;
      }
      if (state == http::RequestParser::State::Complete) {
        dispatch(c);
        break;
      }
      if (used == data.size()) break;
    }
    return used;
  }

  /// At the end of a head: turns the request away if the queue is full
  /// (before reading its body), or tells a client that waits for it to send
  /// the body. Returns whether the request goes on.
  bool admit(Connection& c) {
    const http::RequestHead& head = c.parser.head();
    c.method = head.method;
    c.path = http::targetPath(head.target).value_or(head.target);
    if (!isProbe(c.method, c.path)) {
      bool full;
      {
        std::lock_guard lock(mutex);
        full = queue.size() >= options.maxQueued;
      }
      if (full) {
        ++stats.rejected;
        answer(c, overloaded("the server's work queue is full"), true);
        return false;
      }
    }
    if (head.expectContinue && c.parser.state() == http::RequestParser::State::Body) {
      c.out.push_back("HTTP/1.1 100 Continue\r\n\r\n");
      flush(c);
    }
    return c.phase == Connection::Phase::Reading;
  }

  void dispatch(Connection& c) {
    const http::RequestHead& head = c.parser.head();
    Job job;
    job.fd = c.fd;
    job.connection = c.id;
    job.method = c.method;
    job.path = c.path;
    job.keepAlive = head.keepAlive && !c.peerClosed;
    job.http10 = head.minorVersion == 0;
    job.headOnly = head.method == "HEAD";
    job.start = c.bodyStart;
    job.queuedAt = Clock::now();
    Request& request = job.request;
    request.method = head.method;
    request.path = c.path;
    for (auto& [key, value] : http::parseQuery(http::targetQuery(head.target)))
      request.query.emplace(std::move(key), std::move(value));
    for (const auto& [name, value] : head.fields) {
      // Repeated list fields combine into one (RFC 9110 §5.3); the
      // singletons were refused by the parser when repeated.
      const auto [it, inserted] = request.headers.emplace(name, value);
      if (!inserted) it->second += (sameName(name, "Cookie") ? "; " : ", ") + value;
    }
    request.body = c.parser.takeBody();
    job.multipart = isMultipartFormData(request.header("Content-Type"));

    const bool probe = isProbe(c.method, c.path);
    bool accepted = false;
    {
      std::lock_guard lock(mutex);
      std::deque<Job>& target = probe ? probes : queue;
      if (target.size() < options.maxQueued) {
        target.push_back(std::move(job));
        if (!probe) stats.queued = queue.size();
        accepted = true;
      }
    }
    if (!accepted) {
      ++stats.rejected;
      answer(c, overloaded("the server's work queue is full"), true);
      return;
    }
    (probe ? probeWake : wake).notify_one();
    c.phase = Connection::Phase::Busy;
    updateEvents(c);
  }

  /// Answers a request the parser refused, and closes.
  void refuse(Connection& c, int status, const std::string& message) {
    if (c.method.empty() && c.parser.state() != http::RequestParser::State::Head) {
      c.method = c.parser.head().method;
      c.path = http::targetPath(c.parser.head().target).value_or("");
    }
    answer(c, errorAnswer(status, errorCodeFor(status), message), true);
  }

  /// A response made by the reactor itself (an error or a 503).
  void answer(Connection& c, const Response& response, bool close) {
    logRequest(c.method, c.path, response.status, c.headStart);
    c.out.push_back(serializeHead(response, close, false));
    if (c.method != "HEAD") c.out.push_back(response.body);
    c.closeAfterWrite = close;
    c.phase = Connection::Phase::Writing;
    c.lastWrite = Clock::now();
    flush(c);
  }

  void takeFinished() {
    std::vector<Done> batch;
    {
      std::lock_guard lock(doneMutex);
      batch.swap(finished);
    }
    for (Done& done : batch) {
      const auto it = connections.find(done.fd);
      if (it == connections.end() || it->second->id != done.connection) continue;
      Connection& c = *it->second;
      if (c.phase != Connection::Phase::Busy) continue;
      c.closeAfterWrite = done.close;
      c.out.push_back(std::move(done.head));
      if (!done.body.empty()) c.out.push_back(std::move(done.body));
      c.phase = Connection::Phase::Writing;
      c.lastWrite = Clock::now();
      flush(c);
    }
  }

  void flush(Connection& c) {
    while (!c.out.empty()) {
      std::array<iovec, 8> iov;
      std::size_t count = 0;
      for (auto it = c.out.begin(); it != c.out.end() && count < iov.size(); ++it, ++count) {
        const std::size_t skip = count == 0 ? c.outOffset : 0;
        iov[count].iov_base = const_cast<char*>(it->data()) + skip;
        iov[count].iov_len = it->size() - skip;
      }
      msghdr message{};
      message.msg_iov = iov.data();
      message.msg_iovlen = count;
      const ssize_t r = ::sendmsg(c.fd, &message, MSG_NOSIGNAL);
      if (r < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN || errno == EWOULDBLOCK) break;
        markClosed(c);
        return;
      }
      c.lastWrite = Clock::now();
      auto written = static_cast<std::size_t>(r);
      while (written > 0) {
        const std::size_t left = c.out.front().size() - c.outOffset;
        if (written < left) {
          c.outOffset += written;
          written = 0;
        } else {
          written -= left;
          if (c.out.front().size() >= kTrimAfterBytes) trimmer.request();
          c.out.pop_front();
          c.outOffset = 0;
        }
      }
      // Empty chunks (an empty body) are dropped too.
      while (!c.out.empty() && c.out.front().size() == c.outOffset) {
        c.out.pop_front();
        c.outOffset = 0;
      }
    }
    if (c.out.empty() && c.phase == Connection::Phase::Writing) onWritten(c);
    updateEvents(c);
  }

  /// The response is out: close, or read the next request (perhaps
  /// already buffered behind this one).
  void onWritten(Connection& c) {
    if (c.closeAfterWrite || draining || c.peerClosed) {
      linger(c);
      return;
    }
    c.parser.reset();
    c.headHandled = false;
    c.firstRequest = false;
    c.method.clear();
    c.path.clear();
    c.phase = Connection::Phase::Reading;
    c.idleSince = c.headStart = Clock::now();
    if (!c.in.empty()) {
      const std::string pending = std::move(c.in);
      c.in.clear();
      const std::size_t used = process(c, pending);
      if (c.phase == Connection::Phase::Busy) c.in.assign(pending, used, std::string::npos);
    }
  }

  void linger(Connection& c) {
    ::shutdown(c.fd, SHUT_WR);
    c.phase = Connection::Phase::Lingering;
    c.lingerSince = Clock::now();
    c.in.clear();
    updateEvents(c);
  }

  void updateEvents(Connection& c) {
    using Phase = Connection::Phase;
    if (c.phase == Phase::Closed) return;
    std::uint32_t wanted = 0;
    if (c.phase == Phase::Lingering || (c.phase == Phase::Reading && !c.peerClosed))
      wanted |= EPOLLIN;
    if (!c.out.empty()) wanted |= EPOLLOUT;
    if (wanted != c.events) {
      setEvents(c.fd, wanted);
      c.events = wanted;
    }
  }

  void setEvents(int fd, std::uint32_t wanted) {
    epoll_event event{};
    event.events = wanted;
    event.data.fd = fd;
    ::epoll_ctl(epollFd, EPOLL_CTL_MOD, fd, &event);
  }

  /// Closes at the end of the iteration, so that no caller up the stack
  /// holds a dangling connection.
  void markClosed(Connection& c) {
    if (c.phase == Connection::Phase::Closed) return;
    ::epoll_ctl(epollFd, EPOLL_CTL_DEL, c.fd, nullptr);
    c.phase = Connection::Phase::Closed;
    closed.push_back(c.fd);
  }

  void reap() {
    for (const int fd : closed) {
      ::close(fd);
      connections.erase(fd);
    }
    closed.clear();
  }

  void sweep(Clock::time_point now) {
    using Phase = Connection::Phase;
    using State = http::RequestParser::State;
    if (acceptPaused && !draining) {
      setEvents(listenFd, EPOLLIN);
      acceptPaused = false;
    }
    for (auto& [fd, connection] : connections) {
      Connection& c = *connection;
      switch (c.phase) {
        case Phase::Reading:
          if (!c.parser.started()) {
            // Idle: from the accept (the head deadline), or between requests.
            const auto limit =
                c.firstRequest
                    ? options.headerTimeout
                    : std::chrono::duration_cast<std::chrono::milliseconds>(options.keepAlive);
            if (now - c.idleSince > limit) markClosed(c);
          } else if (c.parser.state() == State::Head) {
            if (now - c.headStart > options.headerTimeout)
              refuse(c, 408,
                     "the request head did not arrive within " +
                         std::to_string(options.headerTimeout.count()) + " ms");
          } else {
            const double allowed =
                std::chrono::duration<double>(options.bodyTimeout).count() +
                static_cast<double>(c.parser.bodyBytes()) /
                    static_cast<double>(std::max<std::size_t>(1, options.minBodyBytesPerSecond));
            if (std::chrono::duration<double>(now - c.bodyStart).count() > allowed)
              refuse(c, 408,
                     "the request body arrived slower than " +
                         std::to_string(options.minBodyBytesPerSecond) + " bytes/s");
          }
          break;
        case Phase::Writing:
          if (now - c.lastWrite > options.ioTimeout) markClosed(c);
          break;
        case Phase::Lingering:
          if (now - c.lingerSince > kLingerTime) markClosed(c);
          break;
        case Phase::Busy:
        case Phase::Closed:
          break;
      }
    }
  }

  /// stop(): no more connections; the queued requests are answered 503,
  /// idle and half-read connections closed; the ones being served finish.
  void beginDrain() {
    draining = true;
    ::epoll_ctl(epollFd, EPOLL_CTL_DEL, listenFd, nullptr);
    ::close(listenFd);
    listenFd = -1;
    std::deque<Job> turnedAway;
    {
      std::lock_guard lock(mutex);
      turnedAway.swap(queue);
      stats.queued = 0;
    }
    for (Job& job : turnedAway) {
      const auto it = connections.find(job.fd);
      if (it == connections.end() || it->second->id != job.connection) continue;
      ++stats.rejected;
      answer(*it->second, shuttingDown(), true);
    }
    for (auto& [fd, connection] : connections) {
      Connection& c = *connection;
      if (c.phase == Connection::Phase::Reading) markClosed(c);
      if (c.phase == Connection::Phase::Writing) c.closeAfterWrite = true;
    }
  }

  const Router& router;
  const HttpServerOptions& options;
  HttpQueueStats& stats;
  http::ParserLimits limits;

  int listenFd = -1, epollFd = -1, wakeFd = -1;
  std::thread reactor;
  std::vector<std::thread> workers;
  std::thread prober;
  std::atomic<bool> stopRequested{false};
  /// Trims the heap after large bodies are freed (kTrimAfterBytes).
  HeapTrimmer trimmer;

  // Shared with the workers, under `mutex`.
  std::mutex mutex;
  std::condition_variable wake, probeWake;
  std::deque<Job> queue, probes;
  bool stopping = false;
  std::mutex doneMutex;
  std::vector<Done> finished;

  // The reactor's own.
  std::unordered_map<int, std::unique_ptr<Connection>> connections;
  std::vector<int> closed;
  std::uint64_t nextId = 0;
  bool draining = false, acceptPaused = false;
  std::array<char, kReadChunk> readBuffer{};
};

HttpServer::HttpServer(const Router& router, HttpServerOptions options)
    : options_(std::move(options)) {
  options_.threads = std::max(1, options_.threads);
  impl_ = std::make_unique<Impl>(router, options_, stats_);
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::start() {
  Impl& impl = *impl_;
  raiseOpenFileLimit();
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(options_.port);
  const std::string where = options_.host + ":" + service;
  if (const int error = ::getaddrinfo(options_.host.c_str(), service.c_str(), &hints, &found))
    throw std::runtime_error("cannot listen on " + where + ": " + ::gai_strerror(error));
  std::string failure = "no address";
  for (addrinfo* a = found; a && impl.listenFd < 0; a = a->ai_next) {
    const int fd =
        ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    // SO_REUSEADDR alone: with SO_REUSEPORT a second server started on a
    // port in use would silently share it.
    const int yes = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, SOMAXCONN) == 0) {
      impl.listenFd = fd;
    } else {
      failure = std::strerror(errno);
      ::close(fd);
    }
  }
  ::freeaddrinfo(found);
  if (impl.listenFd < 0) throw std::runtime_error("cannot listen on " + where + ": " + failure);
  sockaddr_storage bound{};
  socklen_t length = sizeof bound;
  ::getsockname(impl.listenFd, reinterpret_cast<sockaddr*>(&bound), &length);
  port_ = bound.ss_family == AF_INET6
              ? ntohs(reinterpret_cast<const sockaddr_in6&>(bound).sin6_port)
              : ntohs(reinterpret_cast<const sockaddr_in&>(bound).sin_port);

  impl.epollFd = ::epoll_create1(EPOLL_CLOEXEC);
  impl.wakeFd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (impl.epollFd < 0 || impl.wakeFd < 0) {
    ::close(impl.listenFd);
    throw std::runtime_error("the HTTP server failed to start: " +
                             std::string(std::strerror(errno)));
  }
  for (const int fd : {impl.listenFd, impl.wakeFd}) {
    epoll_event event{};
    event.events = EPOLLIN;
    event.data.fd = fd;
    ::epoll_ctl(impl.epollFd, EPOLL_CTL_ADD, fd, &event);
  }
  for (int i = 0; i < options_.threads; ++i)
    impl.workers.emplace_back([&impl] { impl.work(impl.queue, impl.wake, true); });
  impl.prober = std::thread([&impl] { impl.work(impl.probes, impl.probeWake, false); });
  impl.reactor = std::thread([&impl] { impl.run(); });
}

void HttpServer::stop() {
  Impl& impl = *impl_;
  if (!impl.reactor.joinable()) return;
  impl.stopRequested = true;
  impl.wakeReactor();
  impl.reactor.join();
  {
    std::lock_guard lock(impl.mutex);
    impl.stopping = true;
  }
  impl.wake.notify_all();
  impl.probeWake.notify_all();
  for (std::thread& worker : impl.workers) worker.join();
  impl.workers.clear();
  impl.prober.join();
  for (auto& [fd, connection] : impl.connections) ::close(fd);
  impl.connections.clear();
  if (impl.listenFd >= 0) ::close(impl.listenFd);
  impl.listenFd = -1;
  ::close(impl.epollFd);
  ::close(impl.wakeFd);
  impl.epollFd = impl.wakeFd = -1;
}

}  // namespace deform::server

#pragma once
/// HTTP behind a small interface: handlers are plain functions of plain
/// structs, testable without sockets. Only http.cpp includes cpp-httplib.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace deform::server {

/// Orders header names case-insensitively.
struct CaseInsensitiveLess {
  bool operator()(const std::string& a, const std::string& b) const;
};

/// One part of a multipart/form-data body.
struct FormPart {
  std::string name;
  /// The file name the client gave ("" for a plain field).
  std::string filename;
  std::string contentType;
  std::string content;
};

struct Request {
  std::string method;  // "GET", "POST", ...
  std::string path;    // decoded, without the query string
  /// Values of the `{name}` segments of the matched route.
  std::map<std::string, std::string> pathParams;
  std::multimap<std::string, std::string> query;
  std::map<std::string, std::string, CaseInsensitiveLess> headers;
  /// The body, except for multipart/form-data, which comes as `parts`.
  std::string body;
  /// The parts of a multipart/form-data body, ordered by name.
  std::vector<FormPart> parts;

  /// The header's value, or "" when absent.
  std::string header(const std::string& name) const;
  /// The first value of a query parameter.
  std::optional<std::string> queryParam(const std::string& name) const;
  /// The value of a path parameter; "" when the route has none of that name.
  std::string pathParam(const std::string& name) const;
};

struct Response {
  int status = 200;
  std::string contentType;
  std::string body;
  /// Extra headers (Location, X-...).
  std::vector<std::pair<std::string, std::string>> headers;
  /// Set by the Router: the pattern of the route that answered
  /// ("/v1/shapes/{id}"), "static" for the fallback, "unmatched" otherwise;
  /// for metrics, not sent.
  std::string route;
};

/// A JSON response with `body` already serialized.
Response jsonResponse(int status, std::string body);
/// The error shape for any exception (see proto/errors.h).
Response errorResponse(std::exception_ptr error);

using Handler = std::function<Response(const Request&)>;

/// Dispatches requests by method and path pattern.
///
/// Patterns are literal segments and `{name}` segments matching one
/// non-empty segment ("/v1/shapes/{id}/pins"); a parameter may be followed
/// by a literal suffix within its segment ("/weights/{j}.png" matches
/// "/weights/3.png" with j = "3", not "/weights/.png"). An unknown path gets 404, a
/// known path with another method 405 (with an Allow header), both in the
/// error shape; HEAD is served by the GET handler. Exceptions from handlers
/// become error responses (proto::describeError), so `handle` never throws.
class Router {
 public:
  void add(std::string method, const std::string& pattern, Handler handler);
  /// Called for GET/HEAD requests that match no route (static files); it may
  /// throw proto::ApiError 404.
  void setFallback(Handler handler);
  /// Wraps every request: the middleware gets the request and the routing
  /// as `next`, and may answer by itself (authorization, CORS preflight) or
  /// amend next's answer. Its exceptions become error responses too.
  using Middleware = std::function<Response(const Request&, const Handler& next)>;
  void setMiddleware(Middleware middleware);

  Response handle(Request request) const;

 private:
  struct Route {
    std::string method;
    std::vector<std::string> segments;
    Handler handler;
    std::string pattern;
  };
  Response route(Request request) const;
  /// The pattern of the first route matching the path (any method).
  std::string matchedPattern(const Request& request) const;

  std::vector<Route> routes_;
  Handler fallback_;
  Middleware middleware_;
};

/// Counters of an HttpServer's work queue, for metrics.
struct HttpQueueStats {
  /// Connections accepted and waiting for a worker thread.
  std::atomic<std::size_t> queued{0};
  /// Requests answered 503 because the queue was full or they waited too long.
  std::atomic<std::uint64_t> rejected{0};
};

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  /// 0 picks a free port; see HttpServer::port().
  int port = 8080;
  /// Worker threads; connections beyond them queue. A kept-alive connection
  /// holds its worker for up to 5 requests, so fewer workers than clients
  /// dragging at once make every 5th request of each wait (32 clients on 8
  /// workers: p90 about 450 ms against 250 ms on 32, at the same throughput;
  /// deform-load).
  int threads = 32;
  /// Connections that may wait for a worker; the ones past this are answered
  /// 503 with Retry-After by a separate thread, without reading their body.
  std::size_t maxQueued = 256;
  /// A connection that waited longer than this for a worker is answered 503
  /// too: its client has likely given up, and the work would be wasted.
  std::chrono::milliseconds maxQueueWait{10'000};
  /// Socket read and write timeout: a client that sends or reads nothing for
  /// this long is disconnected (a slow upload may take longer in total).
  std::chrono::seconds ioTimeout{30};
  /// Bodies larger than this get 413.
  std::size_t maxBodyBytes = std::size_t{256} << 20;
  /// How long an idle keep-alive connection stays open. stop() waits for
  /// open connections, so this bounds the shutdown time.
  std::chrono::seconds keepAlive{2};
};

/// A listening HTTP server that passes every request to a Router and logs one
/// line per request (method, path, status, milliseconds) through spdlog.
/// RAII: the destructor stops and joins.
class HttpServer {
 public:
  /// @param router  must outlive the server
  HttpServer(const Router& router, HttpServerOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds and starts serving on a background thread; returns once the server
  /// accepts connections.
  /// @throws std::runtime_error if the address cannot be bound
  void start();
  /// Stops accepting, waits for requests in flight and joins. Idempotent.
  void stop();

  /// The bound port (after start()).
  int port() const { return port_; }
  const std::string& host() const { return options_.host; }
  const HttpQueueStats& queueStats() const { return stats_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  HttpServerOptions options_;
  int port_ = 0;
  HttpQueueStats stats_;
};

}  // namespace deform::server

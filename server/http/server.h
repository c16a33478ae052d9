#pragma once
/// The listening HTTP/1.1 server: its options, its queue counters, and the
/// object that binds, starts and stops the reactor and the worker threads.

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace deform::server {

class Router;

/// Counters of an HttpServer's work queue, for metrics.
struct HttpQueueStats {
  /// Complete requests waiting for a worker thread.
  std::atomic<std::size_t> queued{0};
  /// Requests answered 503 because the queue was full, they waited too long,
  /// or the server was stopping.
  std::atomic<std::uint64_t> rejected{0};
};

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  /// 0 picks a free port; see HttpServer::port().
  int port = 8080;
  /// Worker threads running the handlers. Connections do not hold workers:
  /// one reactor thread reads every request whole before a worker sees it,
  /// so a slow or idle client costs a file descriptor and a few KiB.
  int threads = 32;
  /// Complete requests that may wait for a worker; past this they are
  /// answered 503 with Retry-After by the reactor, before their body is read
  /// when the queue is already full at the end of their head.
  std::size_t maxQueued = 256;
  /// A request that waited longer than this for a worker is answered 503
  /// too: its client has likely given up, and the work would be wasted.
  std::chrono::milliseconds maxQueueWait{10'000};
  /// Write timeout: a client that reads nothing of its response for this
  /// long is disconnected.
  std::chrono::seconds ioTimeout{30};
  /// Bodies larger than this get 413, as soon as the Content-Length or the
  /// chunks received say so.
  std::size_t maxBodyBytes = std::size_t{256} << 20;
  /// How long an idle keep-alive connection stays open between requests.
  std::chrono::seconds keepAlive{2};
  /// A request head must arrive whole within this, counted from the accept
  /// for a connection's first request and from the first byte for later
  /// ones (nginx's client_header_timeout); else 408 and close. Each byte
  /// does not restart it, so dripping a head byte by byte holds nothing.
  std::chrono::milliseconds headerTimeout{10'000};
  /// A body must arrive within bodyTimeout plus its length at
  /// minBodyBytesPerSecond, counted from the end of the head; else 408 and
  /// close (a 256 MiB upload at the minimum rate may take 4.5 hours, one
  /// byte every few seconds is closed after bodyTimeout).
  std::chrono::milliseconds bodyTimeout{20'000};
  std::size_t minBodyBytesPerSecond = 16 * 1024;
  /// Largest request head (request line and fields); past it 431.
  std::size_t maxHeaderBytes = 64 * 1024;
  /// Most header fields of a request; past it 431.
  std::size_t maxHeaderFields = 100;
  /// Open connections; one more is answered 503 and closed. The soft limit
  /// of open files is raised to the hard one at start() to fit them.
  std::size_t maxConnections = 10'000;
};

/// A listening HTTP/1.1 server that passes every request to a Router and logs
/// one line per request (method, path, status, milliseconds) through spdlog.
///
/// One reactor thread (epoll, non-blocking sockets) accepts, reads and
/// parses every connection, enforces the deadlines and limits of
/// HttpServerOptions, and writes the responses; `threads` workers run the
/// handlers of complete requests only. GET/HEAD /healthz and /metrics run
/// on a thread of their own, so they answer while every worker is busy.
/// Keep-alive and pipelining (answered in order) are supported.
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
  /// Stops accepting, answers the requests still waiting for a worker 503
  /// shutting_down, waits for those being served to be answered, and joins.
  /// Idempotent.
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

#include "server/http/server.h"

#include <netdb.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <utility>

#include "server/http/heap_trimmer.h"
#include "server/http/reactor.h"
#include "server/http/workers.h"

namespace deform::server {
namespace {

/// Raises the soft limit of open files to the hard one, so that thousands
/// of connections fit (the soft limit is often 1024).
void raiseOpenFileLimit() {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= limit.rlim_max) return;
  limit.rlim_cur = limit.rlim_max;
  if (::setrlimit(RLIMIT_NOFILE, &limit) != 0)
    spdlog::warn("cannot raise the open file limit: {}", std::strerror(errno));
}

/// A non-blocking socket listening on host:port (the first address of the
/// host that binds).
/// @throws std::runtime_error when none binds
int listenOn(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  const std::string where = host + ":" + service;
  if (const int error = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &found))
    throw std::runtime_error("cannot listen on " + where + ": " + ::gai_strerror(error));
  int listenFd = -1;
  std::string failure = "no address";
  for (addrinfo* a = found; a && listenFd < 0; a = a->ai_next) {
    const int fd =
        ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    // SO_REUSEADDR alone: with SO_REUSEPORT a second server started on a
    // port in use would silently share it.
    const int yes = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, SOMAXCONN) == 0) {
      listenFd = fd;
    } else {
      failure = std::strerror(errno);
      ::close(fd);
    }
  }
  ::freeaddrinfo(found);
  if (listenFd < 0) throw std::runtime_error("cannot listen on " + where + ": " + failure);
  return listenFd;
}

/// The port a socket is bound to.
int boundPort(int fd) {
  sockaddr_storage bound{};
  socklen_t length = sizeof bound;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length);
  return bound.ss_family == AF_INET6
             ? ntohs(reinterpret_cast<const sockaddr_in6&>(bound).sin6_port)
             : ntohs(reinterpret_cast<const sockaddr_in&>(bound).sin_port);
}

}  // namespace

struct HttpServer::Impl {
  Impl(const Router& router, const HttpServerOptions& options, HttpQueueStats& stats)
      : pool(router, options, stats, trimmer, [this](http::Done done) {
          reactor.deliver(std::move(done));
        }),
        reactor(options, stats, pool, trimmer) {}

  /// Trims the heap after large bodies are freed (http::kTrimAfterBytes);
  /// first, as the pool and the reactor use it.
  http::HeapTrimmer trimmer;
  http::WorkerPool pool;
  http::Reactor reactor;
  std::thread reactorThread;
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
  const int listenFd = listenOn(options_.host, options_.port);
  port_ = boundPort(listenFd);
  impl.reactor.open(listenFd);
  impl.pool.start();
  impl.reactorThread = std::thread([&impl] { impl.reactor.run(); });
}

void HttpServer::stop() {
  Impl& impl = *impl_;
  if (!impl.reactorThread.joinable()) return;
  impl.reactor.requestStop();
  impl.reactorThread.join();
  // Only then: a worker may still be serving a request whose client left,
  // and hands its response to the reactor's wake-up descriptor.
  impl.pool.stop();
  impl.reactor.close();
}

}  // namespace deform::server

#include "server/http/reactor.h"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace deform::server::http {
namespace {

/// How often the reactor checks deadlines.
constexpr std::chrono::milliseconds kSweepInterval{100};

}  // namespace

Reactor::Reactor(const HttpServerOptions& options, HttpQueueStats& stats, WorkerPool& pool,
                 HeapTrimmer& trimmer)
    : options_(options), stats_(stats), pool_(pool), trimmer_(trimmer) {
  limits_.maxHeadBytes = options.maxHeaderBytes;
  limits_.maxHeaderFields = options.maxHeaderFields;
  limits_.maxBodyBytes = options.maxBodyBytes;
}

void Reactor::open(int listenFd) {
  listenFd_ = listenFd;
  epollFd_ = ::epoll_create1(EPOLL_CLOEXEC);
  wakeFd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (epollFd_ < 0 || wakeFd_ < 0) {
    ::close(listenFd_);
    throw std::runtime_error("the HTTP server failed to start: " +
                             std::string(std::strerror(errno)));
  }
  for (const int fd : {listenFd_, wakeFd_}) {
    epoll_event event{};
    event.events = EPOLLIN;
    event.data.fd = fd;
    ::epoll_ctl(epollFd_, EPOLL_CTL_ADD, fd, &event);
  }
}

void Reactor::requestStop() {
  stopRequested_ = true;
  wake();
}

void Reactor::deliver(Done done) {
  {
    std::lock_guard lock(doneMutex_);
    finished_.push_back(std::move(done));
  }
  wake();
}

void Reactor::wake() {
  const std::uint64_t one = 1;
  while (::write(wakeFd_, &one, sizeof one) < 0 && errno == EINTR) {
  }
}

void Reactor::close() {
  for (auto& [fd, connection] : connections_) ::close(fd);
  connections_.clear();
  if (listenFd_ >= 0) ::close(listenFd_);
  listenFd_ = -1;
  ::close(epollFd_);
  ::close(wakeFd_);
  epollFd_ = wakeFd_ = -1;
}

void Reactor::run() {
  std::array<epoll_event, 256> events;
  Clock::time_point nextSweep = Clock::now() + kSweepInterval;
  while (true) {
    const int n = ::epoll_wait(epollFd_, events.data(), static_cast<int>(events.size()),
                               static_cast<int>(kSweepInterval.count()));
    if (n < 0 && errno != EINTR) {
      spdlog::error("epoll_wait: {}", std::strerror(errno));
      break;
    }
    for (int i = 0; i < n; ++i) {
      const int fd = events[i].data.fd;
      if (fd == listenFd_) {
        acceptAll();
      } else if (fd == wakeFd_) {
        std::uint64_t count;
        (void)!::read(wakeFd_, &count, sizeof count);
      } else {
        const auto it = connections_.find(fd);
        if (it != connections_.end()) onEvent(*it->second, events[i].events);
      }
    }
    takeFinished();
    if (stopRequested_ && !draining_) beginDrain();
    const Clock::time_point now = Clock::now();
    if (now >= nextSweep) {
      sweep(now);
      nextSweep = now + kSweepInterval;
    }
    reap();
    if (draining_ && connections_.empty()) break;
  }
}

void Reactor::acceptAll() {
  for (int k = 0; k < 256; ++k) {
    const int fd = ::accept4(listenFd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
        // Out of descriptors: stop accepting for a sweep instead of
        // spinning on a listener that stays readable.
        if (!acceptPaused_) {
          spdlog::warn("accept: {}; pausing for {} ms", std::strerror(errno),
                       kSweepInterval.count());
          setEvents(listenFd_, 0);
          acceptPaused_ = true;
        }
      }
      return;
    }
    const int yes = 1;
    // Small replies on kept-alive connections would otherwise wait for the
    // client's delayed ACK (Nagle): about 40 ms per call.
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
    if (connections_.size() >= options_.maxConnections) {
      const Response refused = pool_.overloaded(
          "the server has " + std::to_string(options_.maxConnections) + " connections open");
      const std::string text = serializeHead(refused, true, false) + refused.body;
      (void)!::send(fd, text.data(), text.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      ++stats_.rejected;
      ::close(fd);
      continue;
    }
    auto connection = std::make_unique<Connection>(fd, ++nextId_, limits_, Clock::now());
    epoll_event event{};
    event.events = EPOLLIN;
    event.data.fd = fd;
    if (::epoll_ctl(epollFd_, EPOLL_CTL_ADD, fd, &event) != 0) {
      ::close(fd);
      continue;
    }
    connection->events = EPOLLIN;
    connections_.emplace(fd, std::move(connection));
  }
}

void Reactor::onEvent(Connection& c, std::uint32_t events) {
  if (events & (EPOLLERR | EPOLLHUP)) {
    markClosed(c);
    return;
  }
  if (events & EPOLLOUT) flush(c);
  if ((events & EPOLLIN) && c.phase != Phase::Closed) onReadable(c);
}

void Reactor::takeFinished() {
  std::vector<Done> batch;
  {
    std::lock_guard lock(doneMutex_);
    batch.swap(finished_);
  }
  for (Done& done : batch) {
    const auto it = connections_.find(done.fd);
    if (it == connections_.end() || it->second->id != done.connection) continue;
    Connection& c = *it->second;
    if (c.phase != Phase::Busy) continue;
    c.closeAfterWrite = done.close;
    c.out.push_back(std::move(done.head));
    if (!done.body.empty()) c.out.push_back(std::move(done.body));
    c.phase = Phase::Writing;
    c.lastWrite = Clock::now();
    flush(c);
  }
}

void Reactor::updateEvents(Connection& c) {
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

void Reactor::setEvents(int fd, std::uint32_t wanted) {
  epoll_event event{};
  event.events = wanted;
  event.data.fd = fd;
  ::epoll_ctl(epollFd_, EPOLL_CTL_MOD, fd, &event);
}

void Reactor::markClosed(Connection& c) {
  if (c.phase == Phase::Closed) return;
  ::epoll_ctl(epollFd_, EPOLL_CTL_DEL, c.fd, nullptr);
  c.phase = Phase::Closed;
  closed_.push_back(c.fd);
}

void Reactor::reap() {
  for (const int fd : closed_) {
    ::close(fd);
    connections_.erase(fd);
  }
  closed_.clear();
}

void Reactor::sweep(Clock::time_point now) {
  if (acceptPaused_ && !draining_) {
    setEvents(listenFd_, EPOLLIN);
    acceptPaused_ = false;
  }
  for (auto& [fd, connection] : connections_) checkDeadlines(*connection, now);
}

void Reactor::beginDrain() {
  draining_ = true;
  ::epoll_ctl(epollFd_, EPOLL_CTL_DEL, listenFd_, nullptr);
  ::close(listenFd_);
  listenFd_ = -1;
  for (const Job& job : pool_.takeQueued()) {
    const auto it = connections_.find(job.fd);
    if (it == connections_.end() || it->second->id != job.connection) continue;
    ++stats_.rejected;
    answer(*it->second, WorkerPool::shuttingDown(), true);
  }
  for (auto& [fd, connection] : connections_) {
    Connection& c = *connection;
    if (c.phase == Phase::Reading) markClosed(c);
    if (c.phase == Phase::Writing) c.closeAfterWrite = true;
  }
}

}  // namespace deform::server::http

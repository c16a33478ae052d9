#include "server/http/reactor.h"

#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/uio.h>

#include <algorithm>
#include <cerrno>
#include <utility>

#include "server/http/target.h"
#include "server/multipart.h"

namespace deform::server::http {

void Reactor::onReadable(Connection& c) {
  for (std::size_t k = 0; k < kReadsPerWakeUp; ++k) {
    if (c.phase != Phase::Reading && c.phase != Phase::Lingering) break;
    const ssize_t r = ::recv(c.fd, readBuffer_.data(), readBuffer_.size(), 0);
    if (r > 0) {
      if (c.phase == Phase::Lingering) continue;  // dropped
      consume(c, std::string_view(readBuffer_.data(), static_cast<std::size_t>(r)));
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

void Reactor::consume(Connection& c, std::string_view data) {
  if (c.in.empty()) {
    const std::size_t used = process(c, data);
    // The start of the next request, read with this one's end.
    if (used < data.size() && c.phase == Phase::Busy)
      c.in.append(data.data() + used, data.size() - used);
  } else {
    c.in.append(data);
    c.in.erase(0, process(c, c.in));
  }
}

std::size_t Reactor::process(Connection& c, std::string_view data) {
  std::size_t used = 0;
  while (c.phase == Phase::Reading) {
    const bool wasStarted = c.parser.started();
    used += c.parser.feed(data.substr(used));
    const Clock::time_point now = Clock::now();
    // The head deadline counts from the accept for a connection's first
    // request, from its first byte for later ones.
    if (!wasStarted && c.parser.started() && !c.firstRequest) c.headStart = now;
    const RequestParser::State state = c.parser.state();
    if (state == RequestParser::State::Failed) {
      const ParseError& error = c.parser.error();
      refuse(c, error.status, error.message);
      break;
    }
    if (state != RequestParser::State::Head && !c.headHandled) {
      c.headHandled = true;
      c.bodyStart = now;
      if (!admit(c)) break;
    }
    if (state == RequestParser::State::Complete) {
      dispatch(c);
      break;
    }
    if (used == data.size()) break;
  }
  return used;
}

bool Reactor::admit(Connection& c) {
  const RequestHead& head = c.parser.head();
  c.method = head.method;
  c.path = targetPath(head.target).value_or(head.target);
  if (!isProbe(c.method, c.path) && pool_.queueFull()) {
    ++stats_.rejected;
    answer(c, pool_.overloaded("the server's work queue is full"), true);
    return false;
  }
  if (head.expectContinue && c.parser.state() == RequestParser::State::Body) {
    c.out.push_back("HTTP/1.1 100 Continue\r\n\r\n");
    flush(c);
  }
  return c.phase == Phase::Reading;
}

void Reactor::dispatch(Connection& c) {
  const RequestHead& head = c.parser.head();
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
  for (auto& [key, value] : parseQuery(targetQuery(head.target)))
    request.query.emplace(std::move(key), std::move(value));
  for (const auto& [name, value] : head.fields) {
    // Repeated list fields combine into one (RFC 9110 §5.3); the
    // singletons were refused by the parser when repeated.
    const auto [it, inserted] = request.headers.emplace(name, value);
    if (!inserted) it->second += (sameFieldName(name, "Cookie") ? "; " : ", ") + value;
  }
  request.body = c.parser.takeBody();
  job.multipart = isMultipartFormData(request.header("Content-Type"));

  if (!pool_.submit(std::move(job))) {
    ++stats_.rejected;
    answer(c, pool_.overloaded("the server's work queue is full"), true);
    return;
  }
  c.phase = Phase::Busy;
  updateEvents(c);
}

void Reactor::refuse(Connection& c, int status, const std::string& message) {
  if (c.method.empty() && c.parser.state() != RequestParser::State::Head) {
    c.method = c.parser.head().method;
    c.path = targetPath(c.parser.head().target).value_or("");
  }
  answer(c, errorAnswer(status, errorCodeFor(status), message), true);
}

void Reactor::answer(Connection& c, const Response& response, bool close) {
  logRequest(c.method, c.path, response.status, c.headStart);
  c.out.push_back(serializeHead(response, close, false));
  if (c.method != "HEAD") c.out.push_back(response.body);
  c.closeAfterWrite = close;
  c.phase = Phase::Writing;
  c.lastWrite = Clock::now();
  flush(c);
}

void Reactor::flush(Connection& c) {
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
        if (c.out.front().size() >= kTrimAfterBytes) trimmer_.request();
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
  if (c.out.empty() && c.phase == Phase::Writing) onWritten(c);
  updateEvents(c);
}

void Reactor::onWritten(Connection& c) {
  if (c.closeAfterWrite || draining_ || c.peerClosed) {
    linger(c);
    return;
  }
  c.parser.reset();
  c.headHandled = false;
  c.firstRequest = false;
  c.method.clear();
  c.path.clear();
  c.phase = Phase::Reading;
  c.idleSince = c.headStart = Clock::now();
  if (!c.in.empty()) {
    const std::string pending = std::move(c.in);
    c.in.clear();
    const std::size_t used = process(c, pending);
    if (c.phase == Phase::Busy) c.in.assign(pending, used, std::string::npos);
  }
}

void Reactor::linger(Connection& c) {
  ::shutdown(c.fd, SHUT_WR);
  c.phase = Phase::Lingering;
  c.lingerSince = Clock::now();
  c.in.clear();
  updateEvents(c);
}

void Reactor::checkDeadlines(Connection& c, Clock::time_point now) {
  using State = RequestParser::State;
  switch (c.phase) {
    case Phase::Reading:
      if (!c.parser.started()) {
        // Idle: from the accept (the head deadline), or between requests.
        const auto limit =
            c.firstRequest
                ? options_.headerTimeout
                : std::chrono::duration_cast<std::chrono::milliseconds>(options_.keepAlive);
        if (now - c.idleSince > limit) markClosed(c);
      } else if (c.parser.state() == State::Head) {
        if (now - c.headStart > options_.headerTimeout)
          refuse(c, 408,
                 "the request head did not arrive within " +
                     std::to_string(options_.headerTimeout.count()) + " ms");
      } else {
        const double allowed =
            std::chrono::duration<double>(options_.bodyTimeout).count() +
            static_cast<double>(c.parser.bodyBytes()) /
                static_cast<double>(std::max<std::size_t>(1, options_.minBodyBytesPerSecond));
        if (std::chrono::duration<double>(now - c.bodyStart).count() > allowed)
          refuse(c, 408,
                 "the request body arrived slower than " +
                     std::to_string(options_.minBodyBytesPerSecond) + " bytes/s");
      }
      break;
    case Phase::Writing:
      if (now - c.lastWrite > options_.ioTimeout) markClosed(c);
      break;
    case Phase::Lingering:
      if (now - c.lingerSince > kLingerTime) markClosed(c);
      break;
    case Phase::Busy:
    case Phase::Closed:
      break;
  }
}

}  // namespace deform::server::http

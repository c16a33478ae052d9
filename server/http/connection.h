#pragma once
/// The reactor's state of one client connection, and the limits of its
/// reading and lingering.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>

#include "server/http/message.h"
#include "server/http_parser.h"

namespace deform::server::http {

/// After a response that closes the connection, unread request bytes are
/// read and dropped for this long before the socket is closed: closing with
/// unread data sends a reset, which can destroy the response in flight
/// before the client reads it (a 413 to an upload still being sent).
constexpr std::chrono::seconds kLingerTime{2};
/// Bytes read per recv call, and at most per connection per wake-up, so
/// that one fast upload cannot starve the other connections.
constexpr std::size_t kReadChunk = 64 * 1024;
constexpr std::size_t kReadsPerWakeUp = 16;

/// One client connection, owned and touched by the reactor thread only.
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

  Connection(int fd, std::uint64_t id, const ParserLimits& limits, Clock::time_point now)
      : fd(fd), id(id), parser(limits), idleSince(now), headStart(now) {}

  int fd;
  /// Unique over the server's life: a descriptor number is reused, and a
  /// worker's response must not reach a later connection on the same one.
  std::uint64_t id;
  Phase phase = Phase::Reading;
  RequestParser parser;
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

}  // namespace deform::server::http

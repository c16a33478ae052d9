#pragma once
/// The reactor: one thread that accepts, reads, parses and writes every
/// connection on non-blocking sockets (epoll), enforces the deadlines and
/// limits of HttpServerOptions, and hands complete requests to the workers.
///
/// reactor.cpp holds the loop, accepting, the hand-back of responses, the
/// closing of connections and the drain at stop; connection.cpp the life
/// of one connection's requests: parsing, admission, dispatch, writing,
/// lingering and its deadlines.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "server/http/connection.h"
#include "server/http/heap_trimmer.h"
#include "server/http/message.h"
#include "server/http/server.h"
#include "server/http/workers.h"
#include "server/http_parser.h"

namespace deform::server::http {

class Reactor {
 public:
  /// All references must outlive the reactor.
  Reactor(const HttpServerOptions& options, HttpQueueStats& stats, WorkerPool& pool,
          HeapTrimmer& trimmer);
  Reactor(const Reactor&) = delete;
  Reactor& operator=(const Reactor&) = delete;

  /// Takes the listening socket and makes the epoll set and the wake-up
  /// descriptor.
  /// @throws std::runtime_error when they cannot be made (the listening
  ///         socket is closed then)
  void open(int listenFd);
  /// The loop, on the reactor thread: returns once stop is requested and
  /// every connection is closed (or when epoll fails).
  void run();
  /// From any thread: makes run() stop accepting, drain and return.
  void requestStop();
  /// From a worker thread: hands a response over for writing.
  void deliver(Done done);
  /// Once run() has returned and no worker can deliver any more: closes
  /// every descriptor.
  void close();

 private:
  using Phase = Connection::Phase;

  // reactor.cpp
  void wake();
  void acceptAll();
  void onEvent(Connection& c, std::uint32_t events);
  void takeFinished();
  void sweep(Clock::time_point now);
  /// stop(): no more connections; the queued requests are answered 503,
  /// idle and half-read connections closed; the ones being served finish.
  void beginDrain();
  void updateEvents(Connection& c);
  void setEvents(int fd, std::uint32_t wanted);
  /// Closes at the end of the iteration, so that no caller up the stack
  /// holds a dangling connection.
  void markClosed(Connection& c);
  void reap();

  // connection.cpp
  void onReadable(Connection& c);
  void consume(Connection& c, std::string_view data);
  /// Parses what `data` holds of the current request and acts on it;
  /// returns the bytes consumed (the rest belongs to a later request).
  std::size_t process(Connection& c, std::string_view data);
  /// At the end of a head: turns the request away if the queue is full
  /// (before reading its body), or tells a client that waits for it to send
  /// the body. Returns whether the request goes on.
  bool admit(Connection& c);
  void dispatch(Connection& c);
  /// Answers a request the parser refused, and closes.
  void refuse(Connection& c, int status, const std::string& message);
  /// A response made by the reactor itself (an error or a 503).
  void answer(Connection& c, const Response& response, bool close);
  void flush(Connection& c);
  /// The response is out: close, or read the next request (perhaps
  /// already buffered behind this one).
  void onWritten(Connection& c);
  void linger(Connection& c);
  /// Closes or answers 408 a connection past the deadline of its phase.
  void checkDeadlines(Connection& c, Clock::time_point now);

  const HttpServerOptions& options_;
  HttpQueueStats& stats_;
  WorkerPool& pool_;
  /// Trims the heap after large bodies are freed (kTrimAfterBytes).
  HeapTrimmer& trimmer_;
  ParserLimits limits_;

  int listenFd_ = -1, epollFd_ = -1, wakeFd_ = -1;
  std::atomic<bool> stopRequested_{false};
  // Responses from the workers, under doneMutex_.
  std::mutex doneMutex_;
  std::vector<Done> finished_;

  // The reactor thread's own.
  std::unordered_map<int, std::unique_ptr<Connection>> connections_;
  std::vector<int> closed_;
  std::uint64_t nextId_ = 0;
  bool draining_ = false, acceptPaused_ = false;
  std::array<char, kReadChunk> readBuffer_{};
};

}  // namespace deform::server::http

#pragma once
/// Counters and histograms of the service, rendered in the Prometheus text
/// exposition format (version 0.0.4) for `GET /metrics` by prometheus-cpp's
/// core library (its registry and text serializer; the server's own HTTP
/// front serves the text).

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace deform::server {

/// What the service counts. Thread safety: every member function may be
/// called concurrently. Recording is O(log #series) under one mutex plus the
/// series' own lock; rendering is O(#series).
class Metrics {
 public:
  /// Upper bounds of the latency histograms' buckets, seconds (+Inf is
  /// implied).
  static constexpr std::array<double, 10> kLatencyBounds = {0.001, 0.0025, 0.005, 0.01, 0.025,
                                                            0.05,  0.1,    0.25,  1,    5};

  Metrics();
  ~Metrics();
  Metrics(const Metrics&) = delete;
  Metrics& operator=(const Metrics&) = delete;

  /// A request, by the route pattern it matched ("/v1/shapes/{id}/deform",
  /// or "static", "unmatched"), its method and status.
  void observeRequest(const std::string& route, const std::string& method, int status,
                      double seconds);
  /// A precomputation: kind "arap" (the pins' factorization), a pin method's
  /// name, "weights" (bounded biharmonic weights) or "interpolation".
  void observePrecompute(const std::string& kind, double seconds);

  /// The gauges read at scrape time.
  struct Gauges {
    std::size_t sessions = 0;
    std::uint64_t residentBytes = 0;
    std::size_t jobsQueued = 0, jobsRunning = 0;
    std::uint64_t jobsSubmitted = 0;
    /// Precomputations dropped for the memory budget; sessions expired idle.
    std::uint64_t evictions = 0, expirations = 0;
    /// Requests waiting for a worker thread, and those answered 503
    /// because the queue was full or they waited too long.
    std::size_t httpQueued = 0;
    std::uint64_t httpRejected = 0;
  };
  /// The whole exposition: the histograms' series that have been observed,
  /// then `gauges`.
  std::string render(const Gauges& gauges) const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The process's resident set size in bytes (Linux /proc/self/statm), 0 when
/// it cannot be read.
std::uint64_t residentBytes();

}  // namespace deform::server

#pragma once
/// Counters and histograms of the service, rendered in the Prometheus text
/// exposition format (version 0.0.4) for `GET /metrics`.

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <tuple>

namespace deform::server {

/// A latency histogram with fixed buckets, in seconds.
class Histogram {
 public:
  /// Upper bounds of the buckets, seconds (+Inf is implied).
  static constexpr std::array<double, 10> kBounds = {0.001, 0.0025, 0.005, 0.01, 0.025,
                                                     0.05,  0.1,    0.25,  1,    5};
  void observe(double seconds);
  /// The _bucket, _sum and _count lines of `name` with `labels` ("" or
  /// `a="b",c="d"`).
  std::string render(const std::string& name, const std::string& labels) const;

 private:
  std::array<std::uint64_t, kBounds.size()> counts_{};
  std::uint64_t total_ = 0;
  double sum_ = 0;
};

/// What the service counts. Thread safety: every member function may be
/// called concurrently (one mutex; each call is O(1) or O(series)).
class Metrics {
 public:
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
  /// The whole exposition.
  std::string render(const Gauges& gauges) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, Histogram> requests_;
  std::map<std::string, Histogram> precompute_;
};

/// The process's resident set size in bytes (Linux /proc/self/statm), 0 when
/// it cannot be read.
std::uint64_t residentBytes();

}  // namespace deform::server

#pragma once
/// Round trips of one deform call to a real deform-server process, with JSON
/// and with binary (float64) payloads.

#include <sys/types.h>

#include <filesystem>
#include <memory>
#include <string>

#include "bench/bar_problem.h"

namespace deform::bench {

/// A deform-server child process on a free loopback port with a scratch data
/// directory; stopped (SIGTERM, then SIGKILL) and cleaned up on destruction.
class ServerProcess {
 public:
  /// Starts `executable` and waits until GET /healthz answers 200.
  /// @throws std::runtime_error if it cannot start or does not become healthy
  explicit ServerProcess(const std::filesystem::path& executable);
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }

 private:
  void stop();
  bool waitForExit(int timeoutMs);

  std::filesystem::path dataDir_;
  int port_ = 0;
  pid_t pid_ = -1;
};

struct HttpBenchOptions {
  /// Timed calls per payload kind; medians are reported.
  int repeats = 5;
  /// Iterations of each deform call (tolerance 0, so all run).
  int iterations = 10;
};

/// One kind of payload (JSON or binary) over repeated calls; medians.
struct PayloadMeasurements {
  /// Client-side wall time of one deform call, ms.
  double roundTripMs = 0;
  /// The server's solve time for the call, ms (timing_ms.solve or X-Solve-Ms).
  double serverMs = 0;
  /// Median over calls of roundTripMs / serverMs of the same call.
  double overhead = 0;
  /// Iterations the server ran per call.
  double iterations = 0;
};

struct HttpMeasurements {
  PayloadMeasurements json;
  PayloadMeasurements binary;
};

/// Uploads the bar, sets its pins and times deform calls, JSON and binary
/// interleaved. Successive calls alternate between two swing angles so that
/// each starts from the other's pose (the session's warm start) and does
/// real work.
/// @throws std::runtime_error on any unexpected HTTP status or payload
HttpMeasurements measureHttp(const ServerProcess& server, const BarProblem& problem,
                             const HttpBenchOptions& options);

}  // namespace deform::bench

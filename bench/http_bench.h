#pragma once
/// Round trips of one deform call to a real deform-server process, with JSON
/// and with binary (float64) payloads.

#include "bench/bar_problem.h"
#include "bench/server_process.h"

namespace deform::bench {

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

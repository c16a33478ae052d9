#pragma once
/// An interactive ARAP drag replayed over binary HTTP against a real
/// deform-server process: one keep-alive client, one request per new target.

#include <Eigen/Core>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/server_process.h"

namespace deform::bench {

/// One drag's requests, in order; every vector has one entry per request.
struct HttpDragRun {
  /// Client-side wall time per request, ms: from sending it to its whole body received.
  std::vector<double> ms;
  /// The server's solve time per request (X-Solve-Ms), ms.
  std::vector<double> serverMs;
  /// Iterations the server ran per request (X-Iterations).
  std::vector<int> iterations;
  /// The last iteration's relative energy decrease (X-Relative-Change); NaN
  /// when the server sent none.
  std::vector<double> relativeChange;
  /// #V×2 answered vertices per request, float64.
  std::vector<Eigen::MatrixX2d> poses;
  /// Client-side wall time of the PUT pins call (which factors the system), ms.
  double pinsMs = 0;
};

/// Uploads problem.mesh as a new shape, sets problem.pins as vertex pins, then
/// sends `steps` ARAP deform requests whose targets swing the right column by
/// kSwingDegrees·i/steps, i = 1..steps (swungTargets). Each is a binary
/// float64 body with only method=arap in the query, so the server's default
/// iterations, tolerance and options apply, and asks for a binary answer. All
/// go over one keep-alive connection, each sent once the previous answer has
/// arrived (and `pauseMs` later, not counted in `ms`), so the session's pose
/// (the warm start) follows the drag. The shape is deleted afterwards.
/// @throws std::runtime_error on any unexpected status or payload (with the body's error text)
HttpDragRun runHttpDrag(const ServerProcess& server, const BarProblem& problem, int steps,
                        int pauseMs = 0);

}  // namespace deform::bench

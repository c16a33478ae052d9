#include "bench/drag_http.h"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

#include "bench/bench_support.h"
#include "bench/http_client.h"

namespace deform::bench {
namespace {

/// The header `name` as a number; NaN when it is "null", or absent and not
/// `required`.
/// @throws std::runtime_error if it is required and absent, or not a number
double headerValue(const httplib::Response& response, const char* name, bool required,
                   const std::string& what) {
  const std::string text = response.get_header_value(name);
  if (text.empty() && !required) return NAN;
  if (text == "null") return NAN;
  try {
    std::size_t used = 0;
    const double value = std::stod(text, &used);
    if (used == text.size()) return value;
  } catch (const std::logic_error&) {
  }
  throw std::runtime_error(what + ": header " + name + " is \"" + text + "\", not a number");
}

}  // namespace

HttpDragRun runHttpDrag(const ServerProcess& server, const BarProblem& problem, int steps,
                        int pauseMs) {
  if (steps < 1) throw std::runtime_error("a drag needs at least one step");
  httplib::Client client = makeClient(server.port());
  const std::string id = createShape(client, problem.mesh);
  HttpDragRun run;
  const auto pinsStart = Clock::now();
  setPins(client, id, problem.pins);
  run.pinsMs = msSince(pinsStart);

  const std::string path = "/v1/shapes/" + id + "/deform";
  const std::string what = "POST " + path + " (binary)";
  const httplib::Headers headers = {{"Accept", kOctetStream}};
  const Eigen::Index nv = problem.mesh.vertices.rows();
  for (int i = 1; i <= steps; ++i) {
    const std::string body = encodeTargets(swungTargets(problem, kSwingDegrees * i / steps));
    if (pauseMs > 0) std::this_thread::sleep_for(std::chrono::milliseconds(pauseMs));
    const auto start = Clock::now();
    const auto result = client.Post(path + "?method=arap", headers, body, kOctetStream);
    const double ms = msSince(start);
    const auto& response = expectStatus(result, 200, what);
    if (response.body.size() != static_cast<std::size_t>(nv) * 2 * sizeof(double))
      throw std::runtime_error(what + ": a reply of " + std::to_string(response.body.size()) +
                               " bytes, not #V×2 float64");
    run.ms.push_back(ms);
    run.serverMs.push_back(headerValue(response, "X-Solve-Ms", true, what));
    run.iterations.push_back(static_cast<int>(headerValue(response, "X-Iterations", true, what)));
    run.relativeChange.push_back(headerValue(response, "X-Relative-Change", false, what));
    run.poses.push_back(decodeVertices(response.body));
  }
  const auto deleted = client.Delete("/v1/shapes/" + id);
  expectStatus(deleted, 204, "DELETE /v1/shapes/" + id);
  return run;
}

}  // namespace deform::bench

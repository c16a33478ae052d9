// http_bench.h comes first and brings Eigen in before httplib, whose
// <resolv.h> defines a macro `_res` that clashes with Eigen's sparse headers.
#include "bench/http_bench.h"

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "bench/http_client.h"

namespace deform::bench {
namespace {

using Json = nlohmann::json;

constexpr const char* kJson = "application/json";
/// The second swing angle the calls alternate with.
constexpr double kAlternateSwingDegrees = 45;

struct CallResult {
  double roundTripMs = 0;
  double serverMs = 0;  // the server's solve time: timing_ms.solve / X-Solve-Ms
  int iterations = 0;
};

CallResult jsonDeform(httplib::Client& client, const std::string& id,
                      const Eigen::MatrixX2d& targets, int iterations, Eigen::Index vertexCount) {
  const std::string path = "/v1/shapes/" + id + "/deform";
  const Json body = {{"method", "arap"},
                     {"targets", verticesJson(targets)},
                     {"iterations", iterations},
                     {"tolerance", 0}};
  CallResult call;
  const auto start = Clock::now();
  const auto result = client.Post(path, body.dump(), kJson);
  const Json reply = Json::parse(expectStatus(result, 200, "POST " + path).body);
  if (static_cast<Eigen::Index>(reply.at("vertices").size()) != vertexCount)
    throw std::runtime_error("POST " + path + ": wrong number of vertices in the reply");
  call.roundTripMs = msSince(start);
  call.serverMs = reply.at("timing_ms").at("solve").get<double>();
  call.iterations = reply.at("iterations").get<int>();
  return call;
}

CallResult binaryDeform(httplib::Client& client, const std::string& id,
                        const Eigen::MatrixX2d& targets, int iterations, Eigen::Index vertexCount) {
  const std::string path = "/v1/shapes/" + id + "/deform";
  const std::string query =
      path + "?method=arap&iterations=" + std::to_string(iterations) + "&tolerance=0";
  const httplib::Headers headers = {{"Accept", kOctetStream}};
  const std::string body = encodeTargets(targets);
  CallResult call;
  const auto start = Clock::now();
  const auto result = client.Post(query, headers, body, kOctetStream);
  const auto& response = expectStatus(result, 200, "POST " + path + " (binary)");
  if (response.body.size() != static_cast<std::size_t>(vertexCount) * 2 * sizeof(double))
    throw std::runtime_error("POST " + path + " (binary): the reply is not #V×2 float64");
  call.roundTripMs = msSince(start);
  call.serverMs = headerNumber(response, "X-Solve-Ms");
  call.iterations = static_cast<int>(headerNumber(response, "X-Iterations"));
  return call;
}

/// Medians over calls.
PayloadMeasurements summarize(const std::vector<CallResult>& calls) {
  std::vector<double> trip, server, overhead, iterations;
  for (const CallResult& call : calls) {
    trip.push_back(call.roundTripMs);
    server.push_back(call.serverMs);
    overhead.push_back(call.roundTripMs / call.serverMs);
    iterations.push_back(call.iterations);
  }
  PayloadMeasurements out;
  out.roundTripMs = median(std::move(trip));
  out.serverMs = median(std::move(server));
  out.overhead = median(std::move(overhead));
  out.iterations = median(std::move(iterations));
  return out;
}

}  // namespace

HttpMeasurements measureHttp(const ServerProcess& server, const BarProblem& problem,
                             const HttpBenchOptions& options) {
  httplib::Client client = makeClient(server.port());
  const std::string id = createShape(client, problem.mesh);
  setPins(client, id, problem.pins);
  const Eigen::MatrixX2d targets[2] = {problem.targets,
                                       swungTargets(problem, kAlternateSwingDegrees)};
  const Eigen::Index nv = problem.mesh.vertices.rows();
  int call = 0;
  const auto nextTargets = [&]() -> const Eigen::MatrixX2d& { return targets[call++ % 2]; };

  // Untimed first call: the session's first deform pays one-off costs.
  (void)jsonDeform(client, id, nextTargets(), options.iterations, nv);
  // Interleaved, so that both kinds meet the same background work (the
  // store writes changed sessions to disk about once a second).
  std::vector<CallResult> json, binary;
  for (int r = 0; r < options.repeats; ++r) {
    json.push_back(jsonDeform(client, id, nextTargets(), options.iterations, nv));
    binary.push_back(binaryDeform(client, id, nextTargets(), options.iterations, nv));
  }
  const std::string path = "/v1/shapes/" + id;
  const auto deleted = client.Delete(path);
  expectStatus(deleted, 204, "DELETE " + path);
  return {summarize(json), summarize(binary)};
}

}  // namespace deform::bench

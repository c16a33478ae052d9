// http_bench.h comes first and brings Eigen in before httplib, whose
// <resolv.h> defines a macro `_res` that clashes with Eigen's sparse headers.
#include "bench/http_bench.h"

#include <httplib.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"

namespace deform::bench {
namespace {

using Json = nlohmann::json;

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the binary payload is little-endian float64, written here as host doubles");

constexpr const char* kLoopback = "127.0.0.1";
constexpr const char* kOctetStream = "application/octet-stream";
constexpr const char* kJson = "application/json";
/// Large meshes take seconds to upload and factor.
constexpr int kHttpTimeoutSeconds = 300;
/// The second swing angle the calls alternate with.
constexpr double kAlternateSwingDegrees = 45;

httplib::Client makeClient(int port) {
  httplib::Client client(kLoopback, port);
  client.set_keep_alive(true);
  // Without it, Nagle's algorithm holds the body behind the headers until the
  // server's delayed ACK (about 40 ms per call on Linux).
  client.set_tcp_nodelay(true);
  client.set_read_timeout(kHttpTimeoutSeconds, 0);
  client.set_write_timeout(kHttpTimeoutSeconds, 0);
  return client;
}

/// The response, or an exception naming the call and what came back. The
/// reference lives as long as `result`: keep the Result in a variable.
const httplib::Response& expectStatus(const httplib::Result& result, int status,
                                      const std::string& what) {
  if (!result) throw std::runtime_error(what + ": " + httplib::to_string(result.error()));
  if (result->status != status)
    throw std::runtime_error(what + ": HTTP " + std::to_string(result->status) + " " +
                             result->body.substr(0, 300));
  return *result;
}

const httplib::Response& expectStatus(httplib::Result&& result, int status,
                                      const std::string& what) = delete;

Json verticesJson(const Eigen::MatrixX2d& points) {
  Json array = Json::array();
  for (Eigen::Index i = 0; i < points.rows(); ++i) array.push_back({points(i, 0), points(i, 1)});
  return array;
}

std::string createShape(httplib::Client& client, const Mesh2& mesh) {
  Json triangles = Json::array();
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    triangles.push_back({mesh.triangles(t, 0), mesh.triangles(t, 1), mesh.triangles(t, 2)});
  const Json body = {
      {"mesh", {{"vertices", verticesJson(mesh.vertices)}, {"triangles", triangles}}}};
  const auto result = client.Post("/v1/shapes", body.dump(), kJson);
  return Json::parse(expectStatus(result, 201, "POST /v1/shapes").body).at("id").get<std::string>();
}

void setPins(httplib::Client& client, const std::string& id, const std::vector<int>& pins) {
  Json list = Json::array();
  for (int v : pins) list.push_back({{"vertex", v}});
  const std::string path = "/v1/shapes/" + id + "/pins";
  const auto result = client.Put(path, Json{{"pins", list}}.dump(), kJson);
  expectStatus(result, 200, "PUT " + path);
}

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

std::string encodeTargets(const Eigen::MatrixX2d& targets) {
  std::string bytes(static_cast<std::size_t>(targets.rows()) * 2 * sizeof(double), '\0');
  char* out = bytes.data();
  for (Eigen::Index i = 0; i < targets.rows(); ++i)
    for (int c = 0; c < 2; ++c, out += sizeof(double)) {
      const double value = targets(i, c);
      std::memcpy(out, &value, sizeof value);
    }
  return bytes;
}

double headerNumber(const httplib::Response& response, const char* name) {
  return response.has_header(name) ? std::stod(response.get_header_value(name)) : NAN;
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

#include "bench/http_client.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace deform::bench {
namespace {

using Json = nlohmann::json;

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the binary payload is little-endian float64, read and written as host doubles");

constexpr const char* kLoopback = "127.0.0.1";
constexpr const char* kJson = "application/json";
/// Large meshes take seconds to upload and factor.
constexpr int kHttpTimeoutSeconds = 300;

}  // namespace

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

const httplib::Response& expectStatus(const httplib::Result& result, int status,
                                      const std::string& what) {
  if (!result) throw std::runtime_error(what + ": " + httplib::to_string(result.error()));
  if (result->status != status)
    throw std::runtime_error(what + ": HTTP " + std::to_string(result->status) + " " +
                             result->body.substr(0, 300));
  return *result;
}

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

Eigen::MatrixX2d decodeVertices(const std::string& block) {
  constexpr std::size_t kPointBytes = 2 * sizeof(double);
  if (block.size() % kPointBytes != 0)
    throw std::runtime_error("a float64 vertex block of " + std::to_string(block.size()) +
                             " bytes, not a multiple of 16");
  Eigen::MatrixX2d points(static_cast<Eigen::Index>(block.size() / kPointBytes), 2);
  const char* in = block.data();
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    for (int c = 0; c < 2; ++c, in += sizeof(double))
      std::memcpy(&points(i, c), in, sizeof(double));
  return points;
}

double headerNumber(const httplib::Response& response, const char* name) {
  return response.has_header(name) ? std::stod(response.get_header_value(name)) : NAN;
}

}  // namespace deform::bench

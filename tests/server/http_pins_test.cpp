// Point pins and turning pins over real HTTP: a pinned point reaches its
// target exactly under every pin method, the answer says where each pin is
// held, angles travel in JSON and in binary, and what cannot be turned or
// held is refused naming the field.
#include <catch2/catch.hpp>
#include <cmath>

#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// The position of pin `pin` (as the pins answer resolves it) in pose X.
Eigen::Vector2d pinAt(const Mesh2& mesh, const Json& pin, const Eigen::MatrixX2d& X) {
  if (pin.contains("vertex")) return X.row(pin["vertex"].get<int>()).transpose();
  const int t = pin["triangle"].get<int>();
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  for (int k = 0; k < 3; ++k) p += pin["barycentric"][k].get<double>() * X.row(mesh.triangles(t, k)).transpose();
  return p;
}

Json pointPinsBody(const std::vector<Eigen::Vector2d>& points) {
  Json pins = Json::array();
  for (const Eigen::Vector2d& p : points) pins.push_back({{"point", {p.x(), p.y()}}});
  return {{"pins", pins}};
}

/// Points inside the 4×1 bar, none on a vertex (its grid spacing is 0.25).
const std::vector<Eigen::Vector2d> kPoints = {{0.07, 0.13}, {0.11, 0.81}, {3.93, 0.17}, {3.87, 0.88}};

Eigen::MatrixX2d swungTargets() {
  Eigen::MatrixX2d rest(4, 2), targets(4, 2);
  for (int p = 0; p < 4; ++p) rest.row(p) = kPoints[p].transpose();
  targets = rest;
  targets.bottomRows(2) = rigidMotion(rest.bottomRows(2), M_PI / 3, Eigen::Vector2d(0, 0.5), Eigen::Vector2d(0, 0));
  return targets;
}

}  // namespace

TEST_CASE("Point pins are held where they are, by every pin method", "[http][pins]") {
  // ARAP and two-step ARAP hold the point's barycentric combination exactly.
  // The mesh-free methods move the point itself exactly (it is their control
  // point) and answer their map at the vertices, so the mesh, linear in each
  // triangle, passes within its interpolation error of the target.
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const Reply pinned = client.put(shapePath(id, "/pins"), pointPinsBody(kPoints));
  REQUIRE(pinned.status == 200);
  const Json pins = pinned.json()["pins"];
  REQUIRE(pins.size() == 4);
  for (std::size_t p = 0; p < 4; ++p) {
    INFO("pin " << p);
    REQUIRE(pins[p].contains("triangle"));
    CHECK((pinAt(mesh, pins[p], mesh.vertices) - kPoints[p]).norm() < 1e-12);
    CHECK(matrixOf(Json::array({pins[p]["rest"]})).row(0).transpose().isApprox(kPoints[p], 1e-12));
  }
  const Eigen::MatrixX2d targets = swungTargets();
  for (const char* method : {"arap", "arap-two-step", "mls-rigid", "mls-similarity", "mls-affine", "affine", "tps"}) {
    INFO(method);
    Json body = deformBody(targets, 30);
    body["method"] = method;
    if (std::string(method) != "arap") {
      body.erase("iterations");
      body.erase("tolerance");
    }
    const Reply reply = client.post(shapePath(id, "/deform"), body);
    REQUIRE(reply.status == 200);
    const Eigen::MatrixX2d X = matrixOf(reply.json()["vertices"]);
    // (The affine baseline is a least-squares fit: it meets no pin exactly.)
    if (std::string(method) == "affine") continue;
    const bool meshSolve = std::string(method).rfind("arap", 0) == 0;
    for (std::size_t p = 0; p < 4; ++p)
      CHECK((pinAt(mesh, pins[p], X) - targets.row(p).transpose()).norm() < (meshSolve ? 1e-9 : 0.05));
  }
  // The session keeps them: GET answers the same resolved pins.
  CHECK(client.get(shapePath(id)).json()["pins"] == pins);
}

TEST_CASE("Point pins survive a restart", "[http][pins][persistence]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  const Mesh2 mesh = bar();
  std::string id;
  Json pins;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = createShape(client, mesh);
    pins = client.put(shapePath(id, "/pins"), pointPinsBody(kPoints)).json()["pins"];
  }
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(client.get(shapePath(id)).json()["pins"] == pins);
  const Eigen::MatrixX2d targets = swungTargets();
  const Reply reply = client.post(shapePath(id, "/deform"), deformBody(targets, 30));
  REQUIRE(reply.status == 200);
  const Eigen::MatrixX2d X = matrixOf(reply.json()["vertices"]);
  for (std::size_t p = 0; p < 4; ++p) CHECK((pinAt(mesh, pins[p], X) - targets.row(p).transpose()).norm() < 1e-9);
}

TEST_CASE("A turning pin's angle travels in JSON and in binary alike", "[http][pins][turn]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  REQUIRE(client.put(shapePath(id, "/pins"), pointPinsBody({{0.05, 0.5}, {3.95, 0.5}})).status == 200);
  const Json targets = Json::array({Json{{"position", {0.05, 0.5}}, {"angle", 90}}, Json::array({3.95, 0.5})});
  Json body = {{"method", "arap"}, {"targets", targets}, {"iterations", 100}, {"tolerance", 1e-9}};
  const Reply turned = client.post(shapePath(id, "/deform"), body);
  REQUIRE(turned.status == 200);
  const Eigen::MatrixX2d X = matrixOf(turned.json()["vertices"]);
  // The bar's left end (vertex 0 up to the top-left vertex) lies across where it stood.
  const int nx = 17, ny = 5;
  const Eigen::Vector2d end = X.row((ny - 1) * nx) - X.row(0);
  CHECK(std::abs(std::atan2(-end.x(), end.y()) * 180 / M_PI - 90) < 20);
  const Json energy = turned.json()["energy"];
  for (std::size_t k = 1; k < energy.size(); ++k) CHECK(energy[k].get<double>() <= energy[k - 1].get<double>());

  // The same request in binary, from the rest pose again, gives the same pose.
  REQUIRE(client.post(shapePath(id, "/deform"), deformBody((Eigen::MatrixX2d(2, 2) << 0.05, 0.5, 3.95, 0.5).finished())).status == 200);
  Eigen::MatrixX2d positions(2, 2);
  positions << 0.05, 0.5, 3.95, 0.5;
  const Reply binary = client.sendRaw(
      "POST", shapePath(id, "/deform") + "?method=arap&iterations=100&tolerance=1e-9&angles=90,",
      proto::encodeVertices(positions, proto::Dtype::Float64), "application/octet-stream", {});
  REQUIRE(binary.status == 200);
  CHECK(maxDifference(matrixOf(binary.json()["vertices"]), X) < 1e-6);

  // Two-step ARAP turns it as far; the mesh-free methods refuse the angle.
  body = {{"method", "arap-two-step"}, {"targets", targets}};
  const Reply closed = client.post(shapePath(id, "/deform"), body);
  REQUIRE(closed.status == 200);
  const Eigen::MatrixX2d C = matrixOf(closed.json()["vertices"]);
  const Eigen::Vector2d closedEnd = C.row((ny - 1) * nx) - C.row(0);
  CHECK(std::abs(std::atan2(-closedEnd.x(), closedEnd.y()) * 180 / M_PI - 90) < 20);
  body["method"] = "mls-rigid";
  expectError(client.post(shapePath(id, "/deform"), body), 422, "invalid_geometry", "/targets/0/angle");
}

TEST_CASE("Bad point pins and angles are refused naming the field", "[http][pins][errors]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();  // 17 columns, spacing 0.25
  const std::string id = createShape(client, mesh);
  // The midpoint of the edge between pinned vertices 0 and 1.
  Json pins = {{"pins", {{{"vertex", 0}}, {{"vertex", 1}}, {{"point", {0.125, 0.0}}}}}};
  expectError(client.put(shapePath(id, "/pins"), pins), 422, "invalid_geometry", "/pins/2");
  pins = {{"pins", {{{"point", {0.3, 0.3}}}, {{"point", {0.3, 0.3}}}}}};
  expectError(client.put(shapePath(id, "/pins"), pins), 422, "invalid_geometry", "/pins/1");
  REQUIRE(client.put(shapePath(id, "/pins"), pointPinsBody(kPoints)).status == 200);
  // Sent raw: bodies that break the schema on purpose are not recorded for its check.
  const auto deform = [&](const Json& targets) {
    return client.sendRaw("POST", shapePath(id, "/deform"),
                          Json{{"method", "arap"}, {"targets", targets}}.dump(), "application/json", {});
  };
  const Json ok = Json::array({0.07, 0.13});
  expectError(deform({ok, ok, ok, {{"position", {1, 1}}, {"angle", "90"}}}), 400, "invalid_field", "/targets/3/angle");
  expectError(deform({ok, ok, ok, {{"angle", 90}}}), 400, "invalid_field", "/targets/3/position");
  expectError(deform({ok, ok, ok, {{"position", {1, 1}}, {"angel", 90}}}), 400, "invalid_field", "/targets/3/angel");
  Eigen::MatrixX2d four = swungTargets();
  for (const char* angles : {"90", "x,,,", "1e999,,,"}) {
    INFO(angles);
    const Reply reply = client.sendRaw(
        "POST", shapePath(id, "/deform") + "?method=arap&angles=" + angles,
        proto::encodeVertices(four, proto::Dtype::Float64), "application/octet-stream", {});
    expectError(reply, 400, "invalid_field", "/angles");
  }
  // The session still answers.
  CHECK(deform({ok, ok, ok, ok}).status == 200);

  // Two-step ARAP turns at most 32 pins in one request: the bar's two
  // bottom rows pinned (34 vertices), all turned.
  Json many = Json::array(), turned = Json::array();
  for (int v = 0; v < 34; ++v) {
    many.push_back({{"vertex", v}});
    turned.push_back({{"position", {mesh.vertices(v, 0), mesh.vertices(v, 1)}}, {"angle", 10}});
  }
  REQUIRE(client.put(shapePath(id, "/pins"), Json{{"pins", many}}).status == 200);
  const Json twoStep = {{"method", "arap-two-step"}, {"targets", turned}};
  expectError(client.post(shapePath(id, "/deform"), twoStep), 422, "invalid_geometry", "/targets/32/angle");
  turned[32] = Json::array({mesh.vertices(32, 0), mesh.vertices(32, 1)});
  turned[33] = Json::array({mesh.vertices(33, 0), mesh.vertices(33, 1)});
  CHECK(client.post(shapePath(id, "/deform"), Json{{"method", "arap-two-step"}, {"targets", turned}}).status == 200);
}

// The pin methods beside ARAP over real HTTP: two-step ARAP, moving least
// squares and the interpolating baselines, on the same pins and drags.
#include <catch2/catch.hpp>
#include <cmath>

#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// Rigid and affine motions come back to this (absolute, on a bar of size 4).
constexpr double kExactTolerance = 1e-9;

const std::vector<std::string> kPinMethods = {"arap-two-step", "mls-rigid", "mls-similarity",
                                              "mls-affine",    "affine",    "tps"};

Json methodBody(const std::string& method, const Eigen::MatrixX2d& targets) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < targets.rows(); ++i) rows.push_back({targets(i, 0), targets(i, 1)});
  return {{"method", method}, {"targets", rows}};
}

/// Both end columns of the bar and its middle column, so that every method
/// has enough pins and they are not on a line.
std::vector<int> threeColumnPins() {
  std::vector<int> pins = barEndPins();
  for (int j = 0; j < 5; ++j) pins.push_back(j * 17 + 8);
  return pins;
}

}  // namespace

TEST_CASE("Every pin method reproduces a rigid motion of all pins exactly", "[methods]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const std::vector<int> pins = threeColumnPins();
  setPins(client, id, pins);
  const Eigen::Vector2d centre(2, 0.5), shift(0.3, -1.2);
  const Eigen::MatrixX2d moved = rigidMotion(mesh.vertices, 1.1, centre, shift);
  for (const std::string& method : kPinMethods) {
    INFO(method);
    const Reply reply = client.post(
        shapePath(id, "/deform"),
        methodBody(method, rigidMotion(rowsOf(mesh.vertices, pins), 1.1, centre, shift)));
    REQUIRE(reply.status == 200);
    CHECK(reply.json().at("method") == method);
    CHECK(maxDifference(matrixOf(reply.json().at("vertices")), moved) <= kExactTolerance);
    // The result is the session's pose.
    CHECK(maxDifference(matrixOf(client.get(shapePath(id)).json().at("pose")), moved) <=
          kExactTolerance);
  }
}

TEST_CASE("The affine methods reproduce an affine map and the spline passes through its pins",
          "[methods]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const std::vector<int> pins = threeColumnPins();
  setPins(client, id, pins);
  Eigen::Matrix2d A;
  A << 1.3, 0.4, -0.2, 0.7;
  const Eigen::RowVector2d b(0.5, 2.0);
  const Eigen::MatrixX2d sheared = (mesh.vertices * A.transpose()).rowwise() + b;
  for (const std::string method : {"affine", "mls-affine", "tps"}) {
    INFO(method);
    const Reply reply =
        client.post(shapePath(id, "/deform"), methodBody(method, rowsOf(sheared, pins)));
    REQUIRE(reply.status == 200);
    CHECK(maxDifference(matrixOf(reply.json().at("vertices")), sheared) <= kExactTolerance);
  }

  // A bend that no affine map makes: the spline still meets every pin, the
  // affine fit does not.
  const Eigen::MatrixX2d swing = barSwingTargets();
  Eigen::MatrixX2d targets(pins.size(), 2);
  targets.topRows(swing.rows()) = swing;
  for (Eigen::Index k = swing.rows(); k < targets.rows(); ++k)
    targets.row(k) = mesh.vertices.row(pins[k]) + Eigen::RowVector2d(0.2, 0.6);
  const Eigen::MatrixX2d tps = matrixOf(
      client.post(shapePath(id, "/deform"), methodBody("tps", targets)).json().at("vertices"));
  CHECK(maxDifference(rowsOf(tps, pins), targets) <= kExactTolerance);
  const Eigen::MatrixX2d affine = matrixOf(
      client.post(shapePath(id, "/deform"), methodBody("affine", targets)).json().at("vertices"));
  CHECK(maxDifference(rowsOf(affine, pins), targets) > 0.1);
}

TEST_CASE("The methods give different shapes for the same bend", "[methods]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  setPins(client, id, barEndPins());
  const Eigen::MatrixX2d targets = barSwingTargets();
  const Eigen::MatrixX2d arap = matrixOf(
      client.post(shapePath(id, "/deform"), deformBody(targets, 100, 0)).json().at("vertices"));
  std::vector<Eigen::MatrixX2d> results;
  for (const std::string method : {"arap-two-step", "mls-rigid", "tps"}) {
    INFO(method);
    const Reply reply = client.post(shapePath(id, "/deform"), methodBody(method, targets));
    REQUIRE(reply.status == 200);
    const Eigen::MatrixX2d vertices = matrixOf(reply.json().at("vertices"));
    // Each meets the pins (MLS maps a control point to its target).
    CHECK(maxDifference(rowsOf(vertices, barEndPins()), targets) <= kExactTolerance);
    CHECK(maxDifference(vertices, arap) > 0.01);
    for (const Eigen::MatrixX2d& other : results) CHECK(maxDifference(vertices, other) > 0.01);
    results.push_back(vertices);
  }
}

TEST_CASE("A method's precomputation is built once per pin set", "[methods]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  setPins(client, id, barEndPins());
  const Json body = methodBody("arap-two-step", barSwingTargets());
  const Json first = client.post(shapePath(id, "/deform"), body).json();
  CHECK(first.at("timing_ms").at("precompute").get<double>() > 0);
  const Json second = client.post(shapePath(id, "/deform"), body).json();
  CHECK(second.at("timing_ms").at("precompute").get<double>() == 0);
  CHECK(second.at("vertices") == first.at("vertices"));
  // MLS keeps one per alpha.
  Json mls = methodBody("mls-rigid", barSwingTargets());
  CHECK(client.post(shapePath(id, "/deform"), mls).json().at("timing_ms").at("precompute") > 0);
  CHECK(client.post(shapePath(id, "/deform"), mls).json().at("timing_ms").at("precompute") == 0);
  mls["alpha"] = 2;
  const Json sharper = client.post(shapePath(id, "/deform"), mls).json();
  CHECK(sharper.at("timing_ms").at("precompute") > 0);
  // New pins: built again.
  setPins(client, id, barEndPins());
  CHECK(client.post(shapePath(id, "/deform"), body).json().at("timing_ms").at("precompute") > 0);

  SECTION("binary answers carry the same vertices") {
    const Reply binary =
        client.sendRaw("POST", shapePath(id, "/deform?method=arap-two-step"),
                       proto::encodeVertices(barSwingTargets(), proto::Dtype::Float64),
                       "application/octet-stream", {{"Accept", "application/octet-stream"}});
    REQUIRE(binary.status == 200);
    CHECK(binary.header("X-Vertex-Count") == std::to_string(mesh.vertexCount()));
    const Eigen::MatrixX2d vertices = proto::decodeVertices(binary.body, proto::Dtype::Float64, "");
    CHECK(maxDifference(vertices, matrixOf(first.at("vertices"))) == 0);
  }
}

TEST_CASE("Pin methods refuse what they cannot use, naming the field", "[methods]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const Eigen::MatrixX2d two = rowsOf(mesh.vertices, {0, 16});

  const Reply early = client.post(shapePath(id, "/deform"), methodBody("mls-rigid", two));
  CHECK(early.status == 409);
  CHECK(early.errorCode() == "pins_not_set");

  setPins(client, id, {0, 16});
  for (const std::string method : {"mls-affine", "affine", "tps"}) {
    INFO(method);
    const Reply reply = client.post(shapePath(id, "/deform"), methodBody(method, two));
    CHECK(reply.status == 422);
    CHECK(reply.errorField() == "/targets");
    CHECK(reply.json().at("error").at("message").get<std::string>().find(method) !=
          std::string::npos);
  }
  // Two pins are enough for the rigid and similarity variants.
  CHECK(client.post(shapePath(id, "/deform"), methodBody("mls-rigid", two)).status == 200);
  CHECK(client.post(shapePath(id, "/deform"), methodBody("mls-similarity", two)).status == 200);

  const Reply count =
      client.post(shapePath(id, "/deform"), methodBody("mls-rigid", two.topRows(1)));
  CHECK(count.status == 422);
  CHECK(count.errorField() == "/targets");
  Json badAlpha = methodBody("mls-rigid", two);
  badAlpha["alpha"] = 0;
  const Reply alpha =
      client.sendRaw("POST", shapePath(id, "/deform"), badAlpha.dump(), "application/json");
  CHECK(alpha.status == 400);
  CHECK(alpha.errorField() == "/alpha");
  Json badLambda = methodBody("tps", two);
  badLambda["regularization"] = -1;
  const Reply lambda =
      client.sendRaw("POST", shapePath(id, "/deform"), badLambda.dump(), "application/json");
  CHECK(lambda.status == 400);
  CHECK(lambda.errorField() == "/regularization");
  const Reply unknown = client.sendRaw("POST", shapePath(id, "/deform"),
                                       R"({"method": "mls-rigidly", "targets": [[0, 0], [1, 1]]})",
                                       "application/json");
  CHECK(unknown.status == 400);
  CHECK(unknown.errorField() == "/method");
  CHECK(unknown.json().at("error").at("message").get<std::string>().find("arap-two-step") !=
        std::string::npos);
}

TEST_CASE("Mesh-free methods refuse a dense table over the server's limit", "[methods]") {
  TestServerOptions options;
  options.maxDenseEntries = 85 * 8;  // the bar's 85 vertices × (5 pins + 3)
  TestServer server(options);
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const std::vector<int> pins = threeColumnPins();  // 15 pins
  setPins(client, id, pins);
  const Eigen::MatrixX2d targets = rowsOf(mesh.vertices, pins);
  for (const std::string method : {"mls-rigid", "tps"}) {
    const Reply reply = client.post(shapePath(id, "/deform"), methodBody(method, targets));
    INFO(method << ": " << reply.body);
    CHECK(reply.status == 413);
    CHECK(reply.errorField() == "/targets");
  }
  // The sparse methods are not limited by it.
  CHECK(client.post(shapePath(id, "/deform"), methodBody("arap-two-step", targets)).status == 200);
  CHECK(client.post(shapePath(id, "/deform"), methodBody("affine", targets)).status == 200);
  setPins(client, id, {0, 16, 42});
  CHECK(client
            .post(shapePath(id, "/deform"),
                  methodBody("mls-rigid", rowsOf(mesh.vertices, {0, 16, 42})))
            .status == 200);
}

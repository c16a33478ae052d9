// Every kind of bad input gets its status, the error shape and the field that
// is to blame, and the server goes on serving other sessions.
#include <catch2/catch.hpp>
#include <limits>

#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// A server with one healthy session that every test checks afterwards.
struct ServerWithBystander {
  explicit ServerWithBystander(TestServerOptions options = {}) : server(options) {
    ApiClient client(server.port());
    bystander = createShape(client, bar(), "bystander");
    setPins(client, bystander, barEndPins());
  }

  /// The other session still deforms correctly.
  void expectStillServing() {
    ApiClient client(server.port());
    const Eigen::MatrixX2d targets = rowsOf(bar().vertices, barEndPins());
    const Reply reply = client.post(shapePath(bystander, "/deform"), deformBody(targets));
    REQUIRE(reply.status == 200);
    CHECK(maxDifference(matrixOf(reply.json()["vertices"]), bar().vertices) <= 1e-9);
  }

  TestServer server;
  std::string bystander;
};

/// Three vertices of a unit right triangle plus whatever the test adds.
Json triangleMesh(Json vertices, Json triangles) {
  return {{"mesh", {{"vertices", std::move(vertices)}, {"triangles", std::move(triangles)}}}};
}

}  // namespace

TEST_CASE("Malformed JSON is a 400 naming the body", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  expectError(client.sendRaw("POST", "/v1/shapes", "{\"mesh\": [", "application/json"), 400,
              "malformed_json", "");
  expectError(client.sendRaw("POST", "/v1/shapes", "", "application/json"), 400, "malformed_json",
              "");
  fixture.expectStillServing();
}

TEST_CASE("Wrong types are a 400 naming the element", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const auto send = [&](const Json& body) {
    return client.sendRaw("POST", "/v1/shapes", body.dump(), "application/json");
  };
  expectError(send(triangleMesh({{0, 0}, {1, 0}, {"a", 1}}, {{0, 1, 2}})), 400, "invalid_field",
              "/mesh/vertices/2/0");
  expectError(send(triangleMesh({{0, 0}, {1, 0}, {0, 1, 2}}, {{0, 1, 2}})), 400, "invalid_field",
              "/mesh/vertices/2");
  expectError(send(triangleMesh({{0, 0}, {1, 0}, {0, 1}}, {{0, 1.5, 2}})), 400, "invalid_field",
              "/mesh/triangles/0/1");
  expectError(send(triangleMesh({{0, 0}, {1, 0}, {0, 1}}, "none")), 400, "invalid_field",
              "/mesh/triangles");
  expectError(send({{"name", "no mesh"}}), 400, "invalid_field", "/mesh");
  expectError(send(Json::array()), 400, "invalid_field", "");

  const std::string pins = shapePath(fixture.bystander, "/pins");
  expectError(client.sendRaw("PUT", pins, R"({"pins": [{"vertex": "3"}]})", "application/json"),
              400, "invalid_field", "/pins/0/vertex");
  expectError(client.sendRaw("PUT", pins, R"({"pins": [{"vertex": 1, "point": [0, 0]}]})",
                             "application/json"),
              400, "invalid_field", "/pins/0");

  const std::string deform = shapePath(fixture.bystander, "/deform");
  expectError(client.sendRaw("POST", deform, R"({"method": "arap", "targets": [[0, 0], [1]]})",
                             "application/json"),
              400, "invalid_field", "/targets/1");
  expectError(
      client.sendRaw("POST", deform, R"({"method": "arap", "targets": [], "iterations": -1})",
                     "application/json"),
      400, "invalid_field", "/iterations");
  expectError(
      client.sendRaw("POST", deform, R"({"method": "warp", "targets": []})", "application/json"),
      400, "invalid_field", "/method");
  expectError(client.sendRaw("POST", deform + "?method=arap&dtype=float16", std::string(16, '\0'),
                             "application/octet-stream"),
              400, "invalid_field", "/dtype");
  expectError(client.sendRaw("POST", deform + "?method=arap", std::string(20, '\0'),
                             "application/octet-stream"),
              400, "invalid_field", "/targets");
  fixture.expectStillServing();
}

TEST_CASE("Non-finite numbers are a 422 naming the value", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string victim = createShape(client, bar(), "victim");
  setPins(client, victim, {0, 16});
  const std::string deform = shapePath(victim, "/deform");

  for (double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
    for (proto::Dtype dtype : {proto::Dtype::Float64, proto::Dtype::Float32}) {
      Eigen::MatrixX2d targets(2, 2);
      targets << 0, 0, 4, bad;
      const Reply reply =
          client.sendRaw("POST", deform + "?method=arap&dtype=" + proto::dtypeName(dtype),
                         proto::encodeVertices(targets, dtype), "application/octet-stream");
      expectError(reply, 422, "invalid_geometry", "/targets/1/1");
    }
  expectError(
      client.sendRaw("POST", deform, R"({"method": "arap", "targets": [[0, 0], [4, 1e999]]})",
                     "application/json"),
      422, "invalid_geometry", "/targets/1/1");
  expectError(client.sendRaw("POST", "/v1/shapes",
                             R"({"mesh": {"vertices": [[0, 0], [-1e400, 0], [0, 1]],
                                 "triangles": [[0, 1, 2]]}})",
                             "application/json"),
              422, "invalid_geometry", "/mesh/vertices/1/0");
  fixture.expectStillServing();
}

TEST_CASE("Unusable meshes are a 422 naming the triangle", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const Json square = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};

  SECTION("an out-of-range index") {
    expectError(client.post("/v1/shapes", triangleMesh(square, {{0, 1, 2}, {0, 2, 4}})), 422,
                "invalid_geometry", "/mesh/triangles/1/2");
  }
  SECTION("a degenerate triangle") {
    const Json collinear = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {2, 0}};
    expectError(client.post("/v1/shapes", triangleMesh(collinear, {{0, 1, 2}, {0, 1, 4}})), 422,
                "invalid_geometry", "/mesh/triangles/1");
  }
  SECTION("a repeated triangle") {
    expectError(client.post("/v1/shapes", triangleMesh(square, {{0, 1, 2}, {1, 2, 0}})), 422,
                "invalid_geometry", "/mesh/triangles/1");
  }
  SECTION("an edge shared by three triangles") {
    // Edge 0–2 carries triangles 0, 1 and 2.
    const Json fan = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {2, 2}};
    expectError(client.post("/v1/shapes", triangleMesh(fan, {{0, 1, 2}, {0, 2, 3}, {0, 4, 2}})),
                422, "invalid_geometry", "/mesh/triangles/2");
  }
  SECTION("unreadable OBJ text") {
    expectError(client.post("/v1/shapes", {{"obj", "v 0 0\nv 1 0\nf 1 2 x\n"}}), 422,
                "invalid_geometry", "/obj");
  }
  fixture.expectStillServing();
}

TEST_CASE("Bad pins are a 422 naming the pin", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string id = createShape(client, bar(), "victim");
  const std::string pins = shapePath(id, "/pins");

  expectError(client.put(pins, {{"pins", {{{"point", {10.0, 10.0}}}}}}), 422, "invalid_geometry",
              "/pins/0/point");
  expectError(client.put(pins, {{"pins", {{{"vertex", 0}}, {{"vertex", 100000}}}}}), 422,
              "invalid_geometry", "/pins/1/vertex");
  expectError(client.put(pins, pinsBody({3, 3})), 422, "invalid_geometry", "/pins/1");
  fixture.expectStillServing();
}

TEST_CASE("The wrong number of targets is a 422 naming the targets", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  Eigen::MatrixX2d three(3, 2);
  three << 0, 0, 1, 1, 2, 2;
  const std::string deform = shapePath(fixture.bystander, "/deform");
  expectError(client.post(deform, deformBody(three)), 422, "invalid_geometry", "/targets");
  expectError(client.sendRaw("POST", deform + "?method=arap",
                             proto::encodeVertices(three, proto::Dtype::Float64),
                             "application/octet-stream"),
              422, "invalid_geometry", "/targets");
  fixture.expectStillServing();
}

TEST_CASE("Unknown ids, paths and methods are 404 and 405", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string unknown = shapePath(std::string(32, '0'));
  expectError(client.get(unknown), 404, "not_found", "<none>");
  expectError(client.del(unknown), 404, "not_found", "<none>");
  expectError(client.put(unknown + "/pins", pinsBody({0})), 404, "not_found", "<none>");
  expectError(client.post(unknown + "/deform", deformBody(Eigen::MatrixX2d::Zero(1, 2))), 404,
              "not_found", "<none>");
  expectError(client.get("/v1/no-such-thing"), 404, "not_found", "<none>");

  const Reply wrongMethod = client.sendRaw("PATCH", "/v1/shapes", "{}", "application/json");
  expectError(wrongMethod, 405, "method_not_allowed", "<none>");
  CHECK(wrongMethod.header("Allow") == "POST, GET");
  fixture.expectStillServing();
}

TEST_CASE("Deforming before pins are set is a 409", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string id = createShape(client, bar(), "unpinned");
  const Reply reply =
      client.post(shapePath(id, "/deform"), deformBody(Eigen::MatrixX2d::Zero(1, 2)));
  expectError(reply, 409, "pins_not_set", "<none>");

  setPins(client, id, {0});
  setPins(client, id, {});  // cleared again
  expectError(client.post(shapePath(id, "/deform"), deformBody(Eigen::MatrixX2d::Zero(1, 2))), 409,
              "pins_not_set", "<none>");
  fixture.expectStillServing();
}

TEST_CASE("A body over the limit is a 413", "[http][errors]") {
  TestServerOptions options;
  options.maxBodyBytes = 64 * 1024;
  ServerWithBystander fixture(options);  // the bystander's mesh is well under the limit
  ApiClient client(fixture.server.port());
  const Reply reply =
      client.sendRaw("POST", "/v1/shapes", std::string(100 * 1024, ' '), "application/json");
  expectError(reply, 413, "payload_too_large", "<none>");
  fixture.expectStillServing();
}

TEST_CASE("A content type the operation does not take is a 415", "[http][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string body = meshBody(bar()).dump();
  expectError(client.sendRaw("POST", "/v1/shapes", body, "text/plain"), 415,
              "unsupported_media_type", "<none>");
  expectError(client.sendRaw("PUT", shapePath(fixture.bystander, "/pins"), pinsBody({0}).dump(),
                             "application/octet-stream"),
              415, "unsupported_media_type", "<none>");
  fixture.expectStillServing();
}

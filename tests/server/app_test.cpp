// The API's handlers called through the router with plain structs: no sockets.
#include "server/app.h"

#include <catch2/catch.hpp>

#include "core/mesh/shapes.h"
#include "proto/binary.h"
#include "proto/codec.h"

using namespace deform;
using namespace deform::server;
using proto::Json;

namespace {

/// An App keeping sessions in memory.
AppOptions inMemory(bool sample = false) {
  AppOptions options;
  options.createSample = sample;
  return options;
}

Response call(const App& app, const std::string& method, const std::string& path,
              const std::string& body = "", const std::string& contentType = "application/json") {
  Request request;
  request.method = method;
  request.path = path.substr(0, path.find('?'));
  if (path.find('?') != std::string::npos) {
    const std::string query = path.substr(path.find('?') + 1);
    std::size_t begin = 0;
    while (begin < query.size()) {
      const std::size_t end = std::min(query.find('&', begin), query.size());
      const std::string pair = query.substr(begin, end - begin);
      request.query.emplace(pair.substr(0, pair.find('=')), pair.substr(pair.find('=') + 1));
      begin = end + 1;
    }
  }
  request.body = body;
  if (!contentType.empty()) request.headers.emplace("Content-Type", contentType);
  return app.router().handle(request);
}

Json json(const Response& response) { return proto::parseJson(response.body); }

std::string meshRequest(const Mesh2& mesh) {
  return proto::dumpJson({{"mesh", proto::meshJson(mesh)}, {"name", "grid"}});
}

}  // namespace

TEST_CASE("The app creates the sample bar once", "[app]") {
  App app(inMemory(true));
  REQUIRE(app.sampleShapeId().size() == 32);
  const Json list = json(call(app, "GET", "/v1/shapes"));
  REQUIRE(list["shapes"].size() == 1);
  CHECK(list["shapes"][0]["name"] == kSampleShapeName);
  CHECK(list["shapes"][0]["components"] == 1);
  CHECK(json(call(app, "GET", "/healthz"))["sessions"] == 1);
  // Also where shapes are not listed.
  const Json sample = json(call(app, "GET", "/v1/sample"));
  CHECK(sample["id"] == app.sampleShapeId());
  CHECK(sample["mesh"]["vertices"].size() == 41 * 11);
}

TEST_CASE("Handlers create, pin and deform a shape", "[app]") {
  App app(inMemory());
  const Mesh2 mesh = makeGrid(5, 3, 0, 0, 4, 2);
  const Response created = call(app, "POST", "/v1/shapes", meshRequest(mesh));
  REQUIRE(created.status == 201);
  const std::string id = json(created)["id"];
  CHECK(created.headers.at(0) ==
        std::pair<std::string, std::string>("Location", "/v1/shapes/" + id));

  const Response pins = call(app, "PUT", "/v1/shapes/" + id + "/pins",
                             R"({"pins": [{"vertex": 0}, {"vertex": 14}]})");
  REQUIRE(pins.status == 200);
  CHECK(json(pins)["solver"]["free_vertices"] == 13);

  const Response deformed = call(app, "POST", "/v1/shapes/" + id + "/deform",
                                 R"({"method": "arap", "targets": [[1, 1], [5, 3]]})");
  REQUIRE(deformed.status == 200);
  const Json result = json(deformed);
  CHECK(result["vertices"][0] == Json::array({1.0, 1.0}));
  CHECK(result["vertices"][14] == Json::array({5.0, 3.0}));
  CHECK(json(call(app, "GET", "/v1/shapes/" + id))["pose"] == result["vertices"]);

  SECTION("binary both ways") {
    Eigen::MatrixX2d targets(2, 2);
    targets << 0, 0, 4, 2;
    Request request;
    request.method = "POST";
    request.path = "/v1/shapes/" + id + "/deform";
    request.query = {
        {"method", "arap"}, {"dtype", "float32"}, {"iterations", "200"}, {"tolerance", "0"}};
    request.headers = {{"Content-Type", "application/octet-stream"},
                       {"accept", "text/html, application/octet-stream;q=0.9"}};
    request.body = proto::encodeVertices(targets, proto::Dtype::Float32);
    const Response binary = app.router().handle(request);
    REQUIRE(binary.status == 200);
    CHECK(binary.contentType == "application/octet-stream");
    CHECK(binary.body.size() == 15 * 8);
    const Eigen::MatrixX2d V = proto::decodeVertices(binary.body, proto::Dtype::Float32, "");
    CHECK((V - mesh.vertices).cwiseAbs().maxCoeff() < 1e-5);  // back at rest, to float32
  }
}

TEST_CASE("Handlers reject what they cannot take", "[app]") {
  AppOptions options = inMemory();
  options.limits.maxVertices = 10;
  options.limits.maxPins = 1;
  App app(options);
  const Mesh2 big = makeGrid(4, 3, 0, 0, 3, 2);  // 12 vertices
  const Response tooBig = call(app, "POST", "/v1/shapes", meshRequest(big));
  CHECK(tooBig.status == 413);
  CHECK(json(tooBig)["error"]["field"] == "/mesh/vertices");

  CHECK(call(app, "POST", "/v1/shapes", meshRequest(big), "text/csv").status == 415);
  // No Content-Type at all is taken as JSON (the limit is what stops this one).
  CHECK(call(app, "POST", "/v1/shapes", meshRequest(big), "").status == 413);

  const Mesh2 small = makeGrid(3, 3, 0, 0, 2, 2);
  const std::string id = json(call(app, "POST", "/v1/shapes", meshRequest(small)))["id"];
  const Response manyPins =
      call(app, "PUT", "/v1/shapes/" + id + "/pins", R"({"pins": [{"vertex": 0}, {"vertex": 1}]})");
  CHECK(manyPins.status == 413);
  CHECK(json(manyPins)["error"]["field"] == "/pins");

  CHECK(call(app, "DELETE", "/v1/shapes/" + id).status == 204);
  CHECK(call(app, "DELETE", "/v1/shapes/" + id).status == 404);
}

TEST_CASE("Schemas are found with or without the .json suffix", "[app]") {
  App app(inMemory());
  CHECK(call(app, "GET", "/v1/schemas/shape.json").status == 200);
  CHECK(call(app, "GET", "/v1/schemas/shape").status == 200);
  CHECK(call(app, "GET", "/v1/schemas/..%2fopenapi.json").status == 404);
  CHECK(json(call(app, "GET", "/v1/openapi.json")).contains("openapi"));
}

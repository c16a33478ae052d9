// Bad skinning input gets its status, the error shape and the field to blame,
// and the server goes on serving other sessions.
#include <catch2/catch.hpp>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

constexpr int kColumns = 17;  // bar(): 17×5 over [0,4]×[0,1]
constexpr int kLeftMiddle = 2 * kColumns, kRightMiddle = 2 * kColumns + kColumns - 1;

/// A server with one skinned session that every test checks afterwards.
struct ServerWithBystander {
  ServerWithBystander() {
    ApiClient client(server.port());
    bystander = createShape(client, bar(), "bystander");
    setHandles(client, bystander, pointHandlesBody({kLeftMiddle, kRightMiddle}));
  }

  /// The other session still deforms correctly.
  void expectStillServing() {
    ApiClient client(server.port());
    const Json identity = Json::array({Json::object(), Json::object()});
    const Reply reply = client.post(shapePath(bystander, "/deform"), lbsBody(identity));
    REQUIRE(reply.status == 200);
    CHECK(maxDifference(matrixOf(reply.json()["vertices"]), bar().vertices) <= 1e-9);
  }

  TestServer server;
  std::string bystander;
};

Json point(double x, double y) { return {{"type", "point"}, {"point", {x, y}}}; }
Json bone(double x0, double y0, double x1, double y1) {
  return {{"type", "bone"}, {"from", {x0, y0}}, {"to", {x1, y1}}};
}

}  // namespace

TEST_CASE("Handles outside the shape, coincident or of zero length are a 422 naming them",
          "[http][skinning][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string victim = createShape(client, bar(), "victim");
  const std::string path = shapePath(victim, "/handles");
  const auto put = [&](const Json& handles) { return client.put(path, {{"handles", handles}}); };

  expectError(put(Json::array({point(0, 0.5), point(5, 0.5)})), 422, "invalid_geometry",
              "/handles/1/point");
  expectError(put(Json::array({bone(-1, 0.5, 1, 0.5)})), 422, "invalid_geometry",
              "/handles/0/from");
  expectError(put(Json::array({point(0, 0.5), bone(1, 0.5, 1, 7)})), 422, "invalid_geometry",
              "/handles/1/to");
  expectError(put(Json::array({{{"type", "point"}, {"vertex", 85}}})), 422, "invalid_geometry",
              "/handles/0/vertex");
  // Coincident: the same vertex, or a point snapping onto another handle's bone.
  expectError(put(Json::array({point(0, 0.5), {{"type", "point"}, {"vertex", kLeftMiddle}}})), 422,
              "invalid_geometry", "/handles/1");
  expectError(put(Json::array({bone(0.25, 0.5, 1.5, 0.5), point(1.0, 0.52)})), 422,
              "invalid_geometry", "/handles/1");
  expectError(put(Json::array({bone(1, 0.5, 1, 0.5)})), 422, "invalid_geometry", "/handles/0");
  // None of that touched the session.
  CHECK_FALSE(client.get(shapePath(victim)).json().contains("handles"));
  fixture.expectStillServing();
}

TEST_CASE("Malformed handles are a 400 naming the member", "[http][skinning][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string path = shapePath(fixture.bystander, "/handles");
  const auto send = [&](const char* body) {
    return client.sendRaw("PUT", path, body, "application/json");
  };
  expectError(send(R"({"handles": {}})"), 400, "invalid_field", "/handles");
  expectError(send(R"({"handles": [{"vertex": 1}]})"), 400, "invalid_field", "/handles/0/type");
  expectError(send(R"({"handles": [{"type": "blob", "vertex": 1}]})"), 400, "invalid_field",
              "/handles/0/type");
  expectError(send(R"({"handles": [{"type": "point"}]})"), 400, "invalid_field", "/handles/0");
  expectError(send(R"({"handles": [{"type": "point", "vertex": 1, "point": [0, 0]}]})"), 400,
              "invalid_field", "/handles/0");
  expectError(send(R"({"handles": [{"type": "bone", "from": [0, 0]}]})"), 400, "invalid_field",
              "/handles/0/to");
  expectError(send(R"({"handles": [{"type": "point", "point": [0, "1"]}]})"), 400, "invalid_field",
              "/handles/0/point/1");
  // The bystander keeps its handles.
  CHECK(client.get(shapePath(fixture.bystander)).json()["handles"].size() == 2);
  fixture.expectStillServing();
}

TEST_CASE("Transforms of the wrong count, shape or kind name the transform",
          "[http][skinning][lbs][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string deform = shapePath(fixture.bystander, "/deform");
  const auto lbs = [&](const std::string& transforms) {
    return client.sendRaw("POST", deform, R"({"method": "lbs", "transforms": )" + transforms + "}",
                          "application/json");
  };
  expectError(lbs("[{}]"), 422, "invalid_geometry", "/transforms");
  expectError(lbs("[{}, {}, {}]"), 422, "invalid_geometry", "/transforms");
  expectError(lbs("[{}, [[1, 0, 0], [0, 1, 0], [0, 0, 1]]]"), 400, "invalid_field",
              "/transforms/1");
  expectError(lbs("[{}, [[1, 0], [0, 1]]]"), 400, "invalid_field", "/transforms/1");
  expectError(lbs("[{}, [[1, 0, 0], [0, \"1\", 0]]]"), 400, "invalid_field", "/transforms/1/1/1");
  expectError(lbs("[{}, 3]"), 400, "invalid_field", "/transforms/1");
  expectError(lbs(R"([{"target": [0, 0], "rotate": 3}, {}])"), 400, "invalid_field",
              "/transforms/0");
  expectError(lbs(R"([{"from": [0, 0]}, {}])"), 400, "invalid_field", "/transforms/0/to");
  expectError(lbs(R"([{}, {"scale": 0}])"), 400, "invalid_field", "/transforms/1/scale");
  expectError(lbs(R"([{}, {"rotate": "90"}])"), 400, "invalid_field", "/transforms/1/rotate");
  // A bone's form on a point handle.
  expectError(lbs(R"([{"from": [0, 0], "to": [1, 0]}, {}])"), 422, "invalid_geometry",
              "/transforms/0");
  // JSON has no infinity: an overflowing number is a non-finite value.
  expectError(lbs("[[[1, 0, 1e999], [0, 1, 0]], {}]"), 422, "invalid_geometry",
              "/transforms/0/0/2");
  expectError(client.sendRaw("POST", deform, R"({"method": "lbs"})", "application/json"), 400,
              "invalid_field", "/transforms");
  // Binary bodies carry ARAP targets only.
  expectError(client.sendRaw("POST", deform + "?method=lbs", std::string(32, '\0'),
                             "application/octet-stream"),
              415, "unsupported_media_type", "<none>");
  fixture.expectStillServing();
}

TEST_CASE("A target on a bone is a 422 naming the transform", "[http][skinning][lbs][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string id = createShape(client, bar(), "bones");
  setHandles(client, id, {{"handles", {bone(0.25, 0.5, 1.5, 0.5), point(4, 0.5)}}});
  expectError(client.sendRaw("POST", shapePath(id, "/deform"),
                             R"({"method": "lbs", "transforms": [{"target": [0, 0]}, {}]})",
                             "application/json"),
              422, "invalid_geometry", "/transforms/0");
  fixture.expectStillServing();
}

TEST_CASE("Skinning before handles is a 409 handles_not_set", "[http][skinning][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string id = createShape(client, bar(), "bare");
  expectError(client.post(shapePath(id, "/deform"), lbsBody(Json::array())), 409, "handles_not_set",
              "<none>");
  expectError(client.get(shapePath(id, "/weights")), 409, "handles_not_set", "<none>");
  expectError(client.get(shapePath(id, "/weights/0.png")), 409, "handles_not_set", "<none>");
  fixture.expectStillServing();
}

TEST_CASE("Heat maps of unknown handles are a 404, bad options a 400",
          "[http][skinning][heatmap][errors]") {
  ServerWithBystander fixture;
  ApiClient client(fixture.server.port());
  const std::string weights = shapePath(fixture.bystander, "/weights/");
  expectError(client.get(weights + "2.png"), 404, "not_found", "<none>");
  expectError(client.get(weights + "x.png"), 404, "not_found", "<none>");
  expectError(client.get(weights + "0.png?width=8"), 400, "invalid_field", "/width");
  expectError(client.get(weights + "0.png?width=wide"), 400, "invalid_field", "/width");
  expectError(client.get(weights + "0.png?wireframe=maybe"), 400, "invalid_field", "/wireframe");
  expectError(client.get(shapePath(fixture.bystander, "/weights?dtype=int8"),
                         {{"Accept", "application/octet-stream"}}),
              400, "invalid_field", "/dtype");
  expectError(client.get(shapePath("0123456789abcdef0123456789abcdef", "/weights/0.png")), 404,
              "not_found", "<none>");
  fixture.expectStillServing();
}

TEST_CASE("Too many handles, or too large a weight table, is a 413 naming the limit",
          "[http][skinning][errors]") {
  TestServerOptions options;
  options.maxWeightEntries = 85 * 3;  // three handles on bar()
  TestServer server(options);
  ApiClient client(server.port());
  const std::string victim = createShape(client, bar(), "victim");
  const std::string path = shapePath(victim, "/handles");
  Json many = Json::array();
  for (int i = 0; i < 257; ++i) many.push_back({{"type", "point"}, {"vertex", i % 85}});
  // Not valid against the request schema (at most 256 handles): not recorded.
  const Reply tooMany =
      client.sendRaw("PUT", path, Json{{"handles", many}}.dump(), "application/json");
  expectError(tooMany, 413, "payload_too_large", "/handles");
  INFO(tooMany.body);
  CHECK(tooMany.json()["error"]["message"].get<std::string>().find("at most 256 handles") !=
        std::string::npos);

  const Json four = Json::array({{{"type", "point"}, {"vertex", 0}}, {{"type", "point"}, {"vertex", 16}},
                                  {{"type", "point"}, {"vertex", 68}}, {{"type", "point"}, {"vertex", 84}}});
  const Reply tooLarge = client.put(path, {{"handles", four}});
  expectError(tooLarge, 413, "payload_too_large", "/handles");
  INFO(tooLarge.body);
  CHECK(tooLarge.json()["error"]["message"].get<std::string>().find("340 weights") !=
        std::string::npos);
  CHECK_FALSE(client.get(shapePath(victim)).json().contains("handles"));
  // Three fit.
  CHECK(client.put(path, {{"handles", Json(four.begin(), four.end() - 1)}}).status == 200);
}

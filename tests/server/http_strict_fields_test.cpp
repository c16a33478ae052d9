// What a first request usually gets wrong, over real HTTP: a misspelt member
// is a 400 naming it (not an option silently left at its default), a deform
// that had nothing left to do still reports its pose's energy, and a colour
// in a query string needs no "#".
#include <catch2/catch.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "core/image/image.h"
#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

constexpr const char* kJson = "application/json";

/// An error that names an unknown member: 400 invalid_field at `field`, the
/// message saying so and, when `suggestion` is given, proposing it.
void expectUnknownMember(const Reply& reply, const std::string& field,
                         const std::string& suggestion = "") {
  INFO(reply.body.substr(0, 400));
  expectError(reply, 400, "invalid_field", field);
  const std::string message = reply.json()["error"]["message"].get<std::string>();
  CHECK(message.find("is not a known member") != std::string::npos);
  if (!suggestion.empty())
    CHECK(message.find("did you mean \"" + suggestion + "\"?") != std::string::npos);
}

/// A 32×24 picture: opaque in the middle, transparent around it.
std::string smallPng() {
  ImageRgba8 image{32, 24, std::vector<std::uint8_t>(32 * 24 * 4)};
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 32; ++x) {
      std::uint8_t* p = &image.pixels[4 * (y * 32 + x)];
      p[0] = static_cast<std::uint8_t>(8 * x);
      p[1] = static_cast<std::uint8_t>(10 * y);
      p[2] = 90;
      p[3] = x < 4 || y < 4 || x >= 28 || y >= 20 ? 0 : 255;
    }
  const std::vector<std::uint8_t> png = encodePng(image);
  return std::string(png.begin(), png.end());
}

/// A session of the bar with both end columns pinned.
std::string pinnedBar(ApiClient& client) {
  const std::string id = createShape(client, bar(), "strict bar");
  setPins(client, id, barEndPins());
  return id;
}

}  // namespace

TEST_CASE("A deform with no iteration left to run reports its pose's energy", "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = pinnedBar(client);
  const Eigen::MatrixX2d targets = barSwingTargets();

  const Reply first = client.post(shapePath(id, "/deform"), deformBody(targets, 200, 0));
  REQUIRE(first.status == 200);
  const double converged = first.json()["energy"].back().get<double>();
  CHECK(converged > 0);  // the pins force a stretch

  // Zero iterations asked for: nothing runs, and the answer is the pose the
  // session holds, with its energy.
  const Reply none = client.post(shapePath(id, "/deform"), deformBody(targets, 0));
  REQUIRE(none.status == 200);
  const Json noneBody = none.json();
  CHECK(noneBody["iterations"] == 0);
  REQUIRE(noneBody["energy"].size() == 1);
  CHECK(noneBody["energy"][0].get<double>() == Approx(converged).epsilon(1e-9));

  // The same deform again, by every acceleration: whether or not a step
  // still runs, the energy is never empty and ends at the converged one.
  for (const std::string acceleration : {"lbfgs", "anderson", "none"}) {
    INFO(acceleration);
    Json body = deformBody(targets, 10, 1e-6);
    body["acceleration"] = acceleration;
    const Reply again = client.post(shapePath(id, "/deform"), body);
    REQUIRE(again.status == 200);
    const Json json = again.json();
    const std::size_t iterations = json["iterations"].get<std::size_t>();
    REQUIRE(json["energy"].size() == std::max<std::size_t>(iterations, 1));
    CHECK(json["energy"].back().get<double>() == Approx(converged).epsilon(1e-6));
  }

  // The binary answer's X-Energy is the same number.
  const std::string block = proto::encodeVertices(targets, proto::Dtype::Float64);
  const Reply binary =
      client.sendRaw("POST", shapePath(id, "/deform?method=arap&iterations=0"), block,
                     "application/octet-stream", {{"Accept", "application/octet-stream"}});
  REQUIRE(binary.status == 200);
  CHECK(binary.header("X-Iterations") == "0");
  CHECK(std::stod(binary.header("X-Energy")) == Approx(converged).epsilon(1e-9));
}

TEST_CASE("Pins at rest need no iteration and answer their zero energy", "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = pinnedBar(client);
  const Eigen::MatrixX2d rest = rowsOf(bar().vertices, barEndPins());
  for (const std::string acceleration : {"lbfgs", "anderson", "none"}) {
    INFO(acceleration);
    Json body = deformBody(rest);
    body["acceleration"] = acceleration;
    const Reply reply = client.post(shapePath(id, "/deform"), body);
    REQUIRE(reply.status == 200);
    const Json json = reply.json();
    REQUIRE(json["energy"].size() >= 1);
    CHECK(json["energy"].back().get<double>() <= 1e-20);
  }
}

TEST_CASE("A misspelt member of a shape, pins or deform is a 400 naming it", "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = pinnedBar(client);
  const Json mesh = meshBody(bar())["mesh"];

  expectUnknownMember(
      client.sendRaw("POST", "/v1/shapes", Json{{"mesh", mesh}, {"nmae", "bar"}}.dump(), kJson),
      "/nmae", "name");
  Json extraMesh = mesh;
  extraMesh["triangle"] = Json::array();
  expectUnknownMember(client.sendRaw("POST", "/v1/shapes", Json{{"mesh", extraMesh}}.dump(), kJson),
                      "/mesh/triangle", "triangles");
  expectUnknownMember(client.sendRaw("POST", "/v1/shapes", Json{{"meshes", mesh}}.dump(), kJson),
                      "/meshes", "mesh");

  const std::string pins = shapePath(id, "/pins");
  expectUnknownMember(client.sendRaw("PUT", pins, R"({"pin": [{"vertex": 0}]})", kJson), "/pin",
                      "pins");
  expectUnknownMember(
      client.sendRaw("PUT", pins, R"({"pins": [{"vertex": 0}, {"vertex": 3, "weight": 2}]})",
                     kJson),
      "/pins/1/weight");
  // The rejected pin sets changed nothing.
  CHECK(client.get(shapePath(id)).json()["pins"].size() == barEndPins().size());

  const std::string deform = shapePath(id, "/deform");
  const Json targets = deformBody(barSwingTargets())["targets"];
  expectUnknownMember(
      client.sendRaw("POST", deform, Json{{"method", "arap"}, {"target", targets}}.dump(), kJson),
      "/target", "targets");
  expectUnknownMember(
      client.sendRaw("POST", deform,
                     Json{{"method", "arap"}, {"targets", targets}, {"iteration", 50}}.dump(),
                     kJson),
      "/iteration", "iterations");
  expectUnknownMember(
      client.sendRaw("POST", deform,
                     Json{{"method", "tps"}, {"targets", targets}, {"tolerence", 0}}.dump(), kJson),
      "/tolerence", "tolerance");
  // A member name is escaped in the pointer as RFC 6901 says.
  expectUnknownMember(
      client.sendRaw("POST", deform,
                     Json{{"method", "arap"}, {"targets", targets}, {"a/b~c", 1}}.dump(), kJson),
      "/a~1b~0c");

  // The binary form's query parameters likewise.
  const std::string block = proto::encodeVertices(barSwingTargets(), proto::Dtype::Float64);
  expectUnknownMember(client.sendRaw("POST", deform + "?method=arap&iteration=50", block,
                                     "application/octet-stream"),
                      "/iteration", "iterations");
  const Reply binary = client.sendRaw("POST", deform + "?method=arap&iterations=5&dtype=float64",
                                      block, "application/octet-stream");
  CHECK(binary.status == 200);
}

TEST_CASE("A misspelt member of handles or transforms is a 400 naming it", "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar(), "skinned bar");
  const std::string handles = shapePath(id, "/handles");
  expectUnknownMember(
      client.sendRaw("PUT", handles, R"({"handles": [{"tpye": "point", "vertex": 0}]})", kJson),
      "/handles/0/tpye", "type");
  expectUnknownMember(client.sendRaw("PUT", handles, R"({"handle": []})", kJson), "/handle",
                      "handles");
  // A member of the other type of handle is not one of this handle's.
  expectUnknownMember(client.sendRaw("PUT", handles,
                                     R"({"handles": [{"type": "point", "vertex": 0},
                                                     {"type": "bone", "vertex": 3,
                                                      "from": [1, 0.5], "to": [3, 0.5]}]})",
                                     kJson),
                      "/handles/1/vertex");
  expectUnknownMember(client.sendRaw("PUT", handles,
                                     R"({"handles": [{"type": "point", "vertex": 0,
                                                      "to": [1, 1]}]})",
                                     kJson),
                      "/handles/0/to");

  setHandles(client, id, pointHandlesBody({0, 84}));
  const std::string deform = shapePath(id, "/deform");
  expectUnknownMember(
      client.sendRaw(
          "POST", deform,
          lbsBody(Json::array({Json{{"targte", {0, 0}}}, Json{{"target", {4, 1}}}})).dump(), kJson),
      "/transforms/0/targte", "target");
  expectUnknownMember(
      client.sendRaw(
          "POST", deform,
          lbsBody(Json::array({Json{{"rotation", 30}}, Json{{"target", {4, 1}}}})).dump(), kJson),
      "/transforms/0/rotation", "rotate");
  expectUnknownMember(
      client.sendRaw("POST", deform, Json{{"method", "lbs"}, {"transform", Json::array()}}.dump(),
                     kJson),
      "/transform", "transforms");
}

TEST_CASE("A misspelt member of a pose, an interpolation or a render is a 400 naming it",
          "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = pinnedBar(client);
  REQUIRE(client.post(shapePath(id, "/poses"), Json{{"name", "B"}}).status == 201);

  expectUnknownMember(
      client.sendRaw("POST", shapePath(id, "/poses"), R"({"name": "C", "pose": "B"})", kJson),
      "/pose");
  CHECK(client.get(shapePath(id, "/poses")).json()["poses"].size() == 1);

  const std::string interpolate = shapePath(id, "/interpolate");
  expectUnknownMember(
      client.sendRaw("POST", interpolate,
                     R"({"from": "rest", "to": {"pose": "B"}, "times": [0.5]})", kJson),
      "/times");
  expectUnknownMember(
      client.sendRaw("POST", interpolate,
                     R"({"from": "rest", "to": {"pose": "B"}, "t": 0.5, "methd": "linear"})",
                     kJson),
      "/methd", "method");
  expectUnknownMember(
      client.sendRaw("POST", interpolate,
                     R"({"from": {"pose": "B", "name": "A"}, "to": "rest", "t": 1})", kJson),
      "/from/name");

  const std::string render = shapePath(id, "/render");
  expectUnknownMember(client.sendRaw("POST", render, R"({"wirefrme": true})", kJson), "/wirefrme",
                      "wireframe");
  expectUnknownMember(
      client.sendRaw("POST", render, R"({"viewport": {"box": [0, 0, 4, 1], "margin": 1}})", kJson),
      "/viewport/margin");
  expectUnknownMember(client.get(shapePath(id, "/render.png?width=64&wirefame=1")), "/wirefame",
                      "wireframe");
  CHECK(client.get(shapePath(id, "/render.png?width=64&wireframe=1")).status == 200);
}

TEST_CASE("A misspelt parameter of a picture upload or a warp is a 400 naming it",
          "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string png = smallPng();
  expectUnknownMember(client.sendRaw("POST", "/v1/shapes?densty=coarse", png, "image/png"),
                      "/densty", "density");
  CHECK(client.sendRaw("POST", "/v1/shapes?density=coarse", png, "image/png").status == 201);

  const std::string points = "rest=[[8,8],[20,8],[14,16]]&targets=[[9,8],[20,8],[14,16]]";
  expectUnknownMember(
      client.sendRaw("POST", "/v1/warp?" + points + "&cellsize=4", png, "image/png"), "/cellsize",
      "cell_size");
  CHECK(client.sendRaw("POST", "/v1/warp?" + points + "&cell_size=4", png, "image/png").status ==
        200);
}

TEST_CASE("A render's background needs no '#' in a query string or in JSON", "[http][strict]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar(), "background bar");
  const std::string path = shapePath(id, "/render.png?width=80&background=");

  const Reply escaped = client.get(path + "%23ff8000");
  REQUIRE(escaped.status == 200);
  for (const std::string colour : {"ff8000", "FF8000", "ff8000ff"}) {
    INFO(colour);
    const Reply plain = client.get(path + colour);
    REQUIRE(plain.status == 200);
    CHECK(plain.body == escaped.body);
    const Reply json =
        client.post(shapePath(id, "/render"), Json{{"width", 80}, {"background", colour}});
    REQUIRE(json.status == 200);
    CHECK(json.body == escaped.body);
  }
  // The corner is the background (the fit viewport leaves a margin).
  const ImageRgba8 picture = decodeImage(escaped.body);
  CHECK(std::vector<int>(picture.pixels.begin(), picture.pixels.begin() + 4) ==
        std::vector<int>{255, 128, 0, 255});
  // All digits: still a colour, not the number 0.
  const Reply black = client.get(path + "000000");
  REQUIRE(black.status == 200);
  CHECK(decodeImage(black.body).pixels[3] == 255);
  expectError(client.get(path + "fff"), 400, "invalid_field", "/background");
}

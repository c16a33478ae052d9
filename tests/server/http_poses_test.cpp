// Stored poses and interpolation between poses over real HTTP.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>

#include "core/image/image.h"
#include "core/mesh/shapes.h"
#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// Key poses come back to this (absolute, on a bar of size 4).
constexpr double kExactTolerance = 1e-9;

Json verticesJson(const Eigen::MatrixX2d& V) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < V.rows(); ++i) rows.push_back({V(i, 0), V(i, 1)});
  return rows;
}

/// The largest change of any edge length between two poses of `mesh`, as a
/// fraction of the edge's length in `reference`.
double largestEdgeChange(const Mesh2& mesh, const Eigen::MatrixX2d& reference,
                         const Eigen::MatrixX2d& pose) {
  double worst = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.triangles(t, k), b = mesh.triangles(t, (k + 1) % 3);
      const double rest = (reference.row(a) - reference.row(b)).norm();
      worst = std::max(worst, std::abs((pose.row(a) - pose.row(b)).norm() - rest) / rest);
    }
  return worst;
}

}  // namespace

TEST_CASE("Poses are stored, listed, read back, replaced and deleted", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  setPins(client, id, barEndPins());
  REQUIRE(client.post(shapePath(id, "/deform"), deformBody(barSwingTargets(), 50, 0)).status ==
          200);
  const Eigen::MatrixX2d current = matrixOf(client.get(shapePath(id)).json().at("pose"));

  // Without vertices, the current pose is stored.
  const Reply stored = client.post(shapePath(id, "/poses"), {{"name", "bent"}});
  REQUIRE(stored.status == 201);
  CHECK(stored.header("Location") == shapePath(id, "/poses/bent"));
  CHECK(maxDifference(matrixOf(stored.json().at("vertices")), current) == 0);
  const Reply given = client.post(shapePath(id, "/poses"),
                                  {{"name", "A.1_x"}, {"vertices", verticesJson(mesh.vertices)}});
  CHECK(given.status == 201);
  CHECK(client.get(shapePath(id, "/poses")).json() ==
        Json{{"poses", {{{"name", "A.1_x"}}, {{"name", "bent"}}}}});
  CHECK(maxDifference(matrixOf(client.get(shapePath(id, "/poses/bent")).json().at("vertices")),
                      current) == 0);
  // The same name again replaces it.
  const Reply replaced = client.post(shapePath(id, "/poses"),
                                     {{"name", "bent"}, {"vertices", verticesJson(mesh.vertices)}});
  CHECK(replaced.status == 200);
  CHECK(maxDifference(matrixOf(client.get(shapePath(id, "/poses/bent")).json().at("vertices")),
                      mesh.vertices) == 0);
  CHECK(client.del(shapePath(id, "/poses/bent")).status == 204);
  CHECK(client.get(shapePath(id, "/poses/bent")).status == 404);
  CHECK(client.del(shapePath(id, "/poses/bent")).status == 404);

  SECTION("bad poses are refused naming the field") {
    const Reply badName =
        client.sendRaw("POST", shapePath(id, "/poses"), R"({"name": "a/b"})", "application/json");
    CHECK(badName.status == 400);
    CHECK(badName.errorField() == "/name");
    const Reply noName = client.sendRaw("POST", shapePath(id, "/poses"), "{}", "application/json");
    CHECK(noName.status == 400);
    CHECK(noName.errorField() == "/name");
    const Reply shortPose =
        client.sendRaw("POST", shapePath(id, "/poses"), R"({"name": "x", "vertices": [[0, 0]]})",
                       "application/json");
    CHECK(shortPose.status == 422);
    CHECK(shortPose.errorField() == "/vertices");
    const Reply nan =
        client.sendRaw("POST", shapePath(id, "/poses"), R"({"name": "x", "vertices": [[0, NaN]]})",
                       "application/json");
    CHECK(nan.status == 400);
    CHECK(client.get(shapePath("0123456789abcdef0123456789abcdef", "/poses")).status == 404);
  }
  SECTION("a shape holds at most 64 poses") {
    for (int k = 0; k < 63; ++k)
      REQUIRE(client.post(shapePath(id, "/poses"), {{"name", "p" + std::to_string(k)}}).status ==
              201);
    const Reply full = client.post(shapePath(id, "/poses"), {{"name", "one-too-many"}});
    CHECK(full.status == 409);
    CHECK(full.errorCode() == "too_many_poses");
    CHECK(client.post(shapePath(id, "/poses"), {{"name", "p0"}}).status ==
          200);  // replacing is fine
  }
}

TEST_CASE("Interpolation passes through both poses exactly, by either method", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  setPins(client, id, barEndPins());
  REQUIRE(client.post(shapePath(id, "/deform"), deformBody(barSwingTargets(), 100, 0)).status ==
          200);
  REQUIRE(client.post(shapePath(id, "/poses"), {{"name", "B"}}).status == 201);
  const Eigen::MatrixX2d B = matrixOf(client.get(shapePath(id, "/poses/B")).json().at("vertices"));

  for (const std::string method : {"arap", "linear"}) {
    INFO(method);
    const Json body = {
        {"from", "rest"}, {"to", {{"pose", "B"}}}, {"t", {0, 0.5, 1}}, {"method", method}};
    const Reply reply = client.post(shapePath(id, "/interpolate"), body);
    REQUIRE(reply.status == 200);
    const Json answer = reply.json();
    const Json& frames = answer.at("frames");
    REQUIRE(frames.size() == 3);
    CHECK(frames[1].at("t") == 0.5);
    CHECK(maxDifference(matrixOf(frames[0].at("vertices")), mesh.vertices) <= kExactTolerance);
    CHECK(maxDifference(matrixOf(frames[2].at("vertices")), B) <= kExactTolerance);
    CHECK(answer.at("timing_ms").at("per_frame").get<double>() >= 0);
    if (method == "arap") {
      // Asking again between the same poses reuses the factorization.
      CHECK(answer.at("timing_ms").at("precompute").get<double>() > 0);
      const Json again = client.post(shapePath(id, "/interpolate"), body).json();
      CHECK(again.at("timing_ms").at("precompute").get<double>() == 0);
      CHECK(again.at("frames") == frames);
    }

    // The binary form carries the same frames.
    const Reply binary =
        client.sendRaw("POST", shapePath(id, "/interpolate"), body.dump(), "application/json",
                       {{"Accept", "application/octet-stream"}});
    REQUIRE(binary.status == 200);
    CHECK(binary.header("X-Frame-Count") == "3");
    const std::size_t block = proto::encodeVertices(mesh.vertices, proto::Dtype::Float64).size();
    REQUIRE(binary.body.size() == 3 * block);
    const Eigen::MatrixX2d middle = proto::decodeVertices(
        std::string_view(binary.body).substr(block, block), proto::Dtype::Float64, "");
    CHECK(maxDifference(middle, matrixOf(frames[1].at("vertices"))) == 0);
  }
}

TEST_CASE("A turn of the whole shape interpolates as a rotation, not a chord", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const Eigen::MatrixX2d turned =
      rigidMotion(mesh.vertices, M_PI / 2, Eigen::Vector2d(2, 0.5), Eigen::Vector2d(1, 1));
  const Json body = {
      {"from", "rest"}, {"to", {{"vertices", verticesJson(turned)}}}, {"t", {0.25, 0.5, 0.75}}};
  const Json arap = client.post(shapePath(id, "/interpolate"), body).json();
  Json linearBody = body;
  linearBody["method"] = "linear";
  const Json linear = client.post(shapePath(id, "/interpolate"), linearBody).json();
  for (std::size_t f = 0; f < 3; ++f) {
    const double arapChange =
        largestEdgeChange(mesh, mesh.vertices, matrixOf(arap.at("frames")[f].at("vertices")));
    const double linearChange =
        largestEdgeChange(mesh, mesh.vertices, matrixOf(linear.at("frames")[f].at("vertices")));
    INFO("t = " << arap.at("frames")[f].at("t") << ": ARAP edges change by at most " << arapChange
                << ", linear blend by " << linearChange);
    CHECK(arapChange <= 1e-9);
    CHECK(linearChange > 0.05);  // cos 45° shortens the mid-frame by 29%
  }
}

TEST_CASE("Interpolation requests are checked, naming the field", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const auto expect = [&](const std::string& body, int status, const std::string& field) {
    const Reply reply =
        client.sendRaw("POST", shapePath(id, "/interpolate"), body, "application/json");
    INFO(body << " → " << reply.body);
    CHECK(reply.status == status);
    CHECK(reply.errorField() == field);
  };
  expect(R"({"to": "rest", "t": 0.5})", 400, "/from");
  expect(R"({"from": "rest", "to": "rest"})", 400, "/t");
  expect(R"({"from": "rest", "to": "rest", "t": [0, 2.5]})", 400, "/t/1");
  expect(R"({"from": "rest", "to": "rest", "t": []})", 400, "/t");
  expect(R"({"from": "rest", "to": "rest", "t": "half"})", 400, "/t");
  expect(R"({"from": "somewhere", "to": "rest", "t": 0.5})", 400, "/from");
  expect(R"({"from": "rest", "to": {"pose": "missing"}, "t": 0.5})", 422, "/to/pose");
  expect(R"({"from": {"vertices": [[0, 0], [1, 1]]}, "to": "rest", "t": 0.5})", 422,
         "/from/vertices");
  expect(R"({"from": "rest", "to": "rest", "t": 0.5, "method": "cubic"})", 400, "/method");
  expect(R"({"from": "rest", "to": "rest", "t": 0.5, "anchor": 100000})", 422, "/anchor");
  // frames × vertices over the server's limit: 413 before any work.
  std::string big = R"({"from": "rest", "to": "rest", "t": [)";
  for (int k = 0; k < 1000; ++k) big += (k ? ",0.5" : "0.5");
  {
    TestServerOptions small;
    small.maxFrameVertices = 10 * mesh.vertexCount();
    TestServer limited(small);
    ApiClient limitedClient(limited.port());
    const std::string other = createShape(limitedClient, mesh);
    const Reply reply = limitedClient.sendRaw("POST", shapePath(other, "/interpolate"), big + "]}",
                                              "application/json");
    CHECK(reply.status == 413);
    CHECK(reply.errorField() == "/t");
    const Reply fine =
        limitedClient.sendRaw("POST", shapePath(other, "/interpolate"),
                              R"({"from": "rest", "to": "rest", "t": [0, 1]})", "application/json");
    CHECK(fine.status == 200);
  }
  std::string many = R"({"from": "rest", "to": "rest", "t": [)";
  for (int k = 0; k < 1001; ++k) many += (k ? ",0.5" : "0.5");
  expect(many + "]}", 400, "/t");
  // A pose with a collapsed triangle cannot be the first.
  Eigen::MatrixX2d flat = mesh.vertices;
  flat.col(1).setZero();
  expect(Json({{"from", {{"vertices", verticesJson(flat)}}}, {"to", "rest"}, {"t", 0.5}}).dump(),
         422, "/from");
}

TEST_CASE("Interpolated frames come as a picture strip or an animation", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const std::string id = createShape(client, mesh);
  const Eigen::MatrixX2d turned =
      rigidMotion(mesh.vertices, M_PI / 2, Eigen::Vector2d(2, 0.5), Eigen::Vector2d::Zero());
  const Json body = {{"from", "rest"},
                     {"to", {{"vertices", verticesJson(turned)}}},
                     {"t", {0, 0.5, 1}},
                     {"frame_width", 120}};
  const Reply strip = client.sendRaw("POST", shapePath(id, "/interpolate"), body.dump(),
                                     "application/json", {{"Accept", "image/png"}});
  REQUIRE(strip.status == 200);
  CHECK(strip.header("Content-Type") == "image/png");
  const ImageRgba8 picture = decodeImage(strip.body);
  CHECK(picture.width == 360);
  CHECK(picture.height == 120);  // the frames' common box is square here
  const Reply gif = client.sendRaw("POST", shapePath(id, "/interpolate"), body.dump(),
                                   "application/json", {{"Accept", "image/gif"}});
  REQUIRE(gif.status == 200);
  CHECK(gif.header("Content-Type") == "image/gif");
  CHECK(gif.body.rfind("GIF8", 0) == 0);
  CHECK(decodeImage(gif.body).width == 120);
}

TEST_CASE("Stored poses survive a restart", "[poses]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  const Mesh2 mesh = bar();
  const Eigen::MatrixX2d turned =
      rigidMotion(mesh.vertices, 0.3, Eigen::Vector2d(2, 0.5), Eigen::Vector2d(0.1, 0));
  std::string id;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = createShape(client, mesh);
    REQUIRE(
        client
            .post(shapePath(id, "/poses"), {{"name", "turned"}, {"vertices", verticesJson(turned)}})
            .status == 201);
  }
  TestServer server(options);
  ApiClient client(server.port());
  const Reply pose = client.get(shapePath(id, "/poses/turned"));
  REQUIRE(pose.status == 200);
  CHECK(maxDifference(matrixOf(pose.json().at("vertices")), turned) == 0);
}

TEST_CASE("Many frames of a large shape are refused as JSON but served as binary", "[poses]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, makeGrid(150, 150, 0, 0, 149, 149));  // 22,500 vertices
  // 100 frames: 2.25M vertices, over the JSON limit of 2M.
  std::string t = "[";
  for (int k = 0; k < 100; ++k) t += (k ? "," : "") + std::to_string(k / 99.0);
  t += "]";
  const std::string body = R"({"from": "rest", "to": "rest", "method": "linear", "t": )" + t + "}";
  const auto start = std::chrono::steady_clock::now();
  const Reply json = client.sendRaw("POST", shapePath(id, "/interpolate"), body, "application/json");
  CHECK(json.status == 413);
  CHECK(json.errorField() == "/t");
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  const Reply binary = ApiClient(server.port())
                           .sendRaw("POST", shapePath(id, "/interpolate?dtype=float32"), body,
                                    "application/json", {{"Accept", "application/octet-stream"}});
  REQUIRE(binary.status == 200);
  CHECK(binary.body.size() == std::size_t{100} * 22500 * 2 * 4);
}

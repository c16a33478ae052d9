// Deformation over real HTTP, in JSON and in binary: the properties of the
// solve survive the wire, and the pose carries over between requests.
#include <catch2/catch.hpp>
#include <cstring>

#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// Rigid motions are reproduced to this (absolute, on a bar of size 4).
constexpr double kRigidTolerance = 1e-9;
/// An energy this small is zero (a rigid pose).
constexpr double kZeroEnergy = 1e-12;
/// float32 keeps about 7 digits of coordinates of size ≤ 5.
constexpr double kFloat32Tolerance = 2e-6;

const Headers kAcceptBinary = {{"Accept", "application/octet-stream"}};

/// A bar with its end columns pinned, ready to deform.
struct PinnedBar {
  Mesh2 mesh = bar();
  std::vector<int> pins = barEndPins();
  std::string id;

  explicit PinnedBar(ApiClient& client) {
    id = createShape(client, mesh);
    setPins(client, id, pins);
  }
};

Eigen::MatrixX2d roundedToFloat32(Eigen::MatrixX2d V) {
  return V.unaryExpr([](double x) { return static_cast<double>(static_cast<float>(x)); });
}

Reply deformBinary(ApiClient& client, const std::string& id, const Eigen::MatrixX2d& targets,
                   proto::Dtype dtype, bool binaryAnswer, const std::string& extraQuery = "") {
  const std::string path =
      shapePath(id, "/deform") + "?method=arap&dtype=" + proto::dtypeName(dtype) + extraQuery;
  return client.sendRaw("POST", path, proto::encodeVertices(targets, dtype),
                        "application/octet-stream", binaryAnswer ? kAcceptBinary : Headers{});
}

}  // namespace

TEST_CASE("Deforming with unmoved pins returns the rest shape", "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Reply reply = client.post(shapePath(shape.id, "/deform"),
                                  deformBody(rowsOf(shape.mesh.vertices, shape.pins)));
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  CHECK(maxDifference(matrixOf(body["vertices"]), shape.mesh.vertices) <= kRigidTolerance);
  for (const Json& energy : body["energy"]) CHECK(energy.get<double>() <= kZeroEnergy);
  for (const char* part : {"solve", "local", "global", "initial_guess", "total"})
    CHECK(body["timing_ms"][part].get<double>() >= 0);
}

TEST_CASE("A rigid motion of all pins moves the whole shape rigidly", "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const double angle = GENERATE(0.7, -2.2);
  const Eigen::MatrixX2d expected =
      rigidMotion(shape.mesh.vertices, angle, Eigen::Vector2d(2, 0.5), Eigen::Vector2d(3, -1.5));
  const Reply reply =
      client.post(shapePath(shape.id, "/deform"), deformBody(rowsOf(expected, shape.pins), 20));
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  CHECK(maxDifference(matrixOf(body["vertices"]), expected) <= kRigidTolerance);
  for (const Json& energy : body["energy"]) CHECK(energy.get<double>() <= kZeroEnergy);
}

TEST_CASE("The energy never increases and pins land exactly on their targets", "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d targets = barSwingTargets();
  const std::string acceleration = GENERATE("lbfgs", "anderson", "none");
  Json request = deformBody(targets, 60, 0);
  request["acceleration"] = acceleration;
  INFO("acceleration " << acceleration);
  const Reply reply =
      client.sendRaw("POST", shapePath(shape.id, "/deform"), request.dump(), "application/json");
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  const std::vector<double> energy = body["energy"];
  REQUIRE(energy.size() == body["iterations"].get<std::size_t>());
  REQUIRE(energy.size() > 1);
  for (std::size_t i = 1; i < energy.size(); ++i) CHECK(energy[i] <= energy[i - 1]);
  CHECK(energy.back() > 0);  // the pins force a stretch
  // Exact: the solver sets pins to their targets and JSON numbers round-trip.
  CHECK(maxDifference(rowsOf(matrixOf(body["vertices"]), shape.pins), targets) == 0);
}

TEST_CASE("The result becomes the pose, and warm-starts the next deform", "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d targets = barSwingTargets();

  const Json first =
      client.post(shapePath(shape.id, "/deform"), deformBody(targets, 200, 1e-6)).json();
  const Json pose = client.get(shapePath(shape.id)).json()["pose"];
  CHECK(pose == first["vertices"]);

  const Json second =
      client.post(shapePath(shape.id, "/deform"), deformBody(targets, 200, 1e-6)).json();
  INFO("cold " << first["iterations"] << " iterations, warm " << second["iterations"]);
  CHECK(second["iterations"].get<int>() < first["iterations"].get<int>());
  CHECK(second["converged"].get<bool>());
  CHECK(second["energy"].back().get<double>() <= first["energy"].back().get<double>());
}

TEST_CASE("Binary float64 targets and vertices give the JSON result", "[http][deform][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar jsonShape(client), binaryShape(client);
  const Eigen::MatrixX2d targets = barSwingTargets();

  const Json json = client.post(shapePath(jsonShape.id, "/deform"), deformBody(targets, 15)).json();
  const Eigen::MatrixX2d expected = matrixOf(json["vertices"]);

  const Reply reply = deformBinary(client, binaryShape.id, targets, proto::Dtype::Float64, true,
                                   "&iterations=15&tolerance=1e-6");
  REQUIRE(reply.status == 200);
  CHECK(reply.header("Content-Type") == "application/octet-stream");
  CHECK(reply.header("X-Vertex-Count") == std::to_string(binaryShape.mesh.vertexCount()));
  CHECK(reply.header("X-Dtype") == "float64");
  CHECK(reply.header("X-Iterations") == std::to_string(json["iterations"].get<int>()));
  CHECK(reply.header("X-Converged") == (json["converged"].get<bool>() ? "true" : "false"));
  CHECK(std::stod(reply.header("X-Energy")) == Approx(json["energy"].back().get<double>()));
  CHECK(std::stod(reply.header("X-Relative-Change")) ==
        Approx(json["relative_change"].get<double>()));
  CHECK(json["relative_change"].get<double>() >= 0);
  CHECK(std::stod(reply.header("X-Timing-Ms")) >= 0);
  CHECK(std::stod(reply.header("X-Solve-Ms")) <= std::stod(reply.header("X-Timing-Ms")));
  REQUIRE(reply.body.size() == static_cast<std::size_t>(binaryShape.mesh.vertexCount()) * 16);
  const Eigen::MatrixX2d vertices = proto::decodeVertices(reply.body, proto::Dtype::Float64, "");
  CHECK(maxDifference(vertices, expected) <= 1e-12);
  CHECK(maxDifference(rowsOf(vertices, binaryShape.pins), targets) == 0);
}

TEST_CASE("Binary float32 works in both directions", "[http][deform][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d expected =
      rigidMotion(shape.mesh.vertices, 1.1, Eigen::Vector2d(2, 0.5), Eigen::Vector2d(-1, 2));
  const Eigen::MatrixX2d targets = rowsOf(expected, shape.pins);

  const Reply reply = deformBinary(client, shape.id, targets, proto::Dtype::Float32, true);
  REQUIRE(reply.status == 200);
  CHECK(reply.header("X-Dtype") == "float32");
  REQUIRE(reply.body.size() == static_cast<std::size_t>(shape.mesh.vertexCount()) * 8);
  const Eigen::MatrixX2d vertices = proto::decodeVertices(reply.body, proto::Dtype::Float32, "");
  CHECK(maxDifference(vertices, expected) <= kFloat32Tolerance);
  // The pins sit on the float32 targets the server received, rounded again on the way back.
  CHECK(maxDifference(rowsOf(vertices, shape.pins), roundedToFloat32(targets)) == 0);
}

TEST_CASE("Either direction can be binary on its own", "[http][deform][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d expected =
      rigidMotion(shape.mesh.vertices, -0.4, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1));
  const Eigen::MatrixX2d targets = rowsOf(expected, shape.pins);

  SECTION("binary request, JSON response") {
    const Reply reply = deformBinary(client, shape.id, targets, proto::Dtype::Float64, false);
    REQUIRE(reply.status == 200);
    CHECK(reply.header("Content-Type") == "application/json");
    CHECK(maxDifference(matrixOf(reply.json()["vertices"]), expected) <= kRigidTolerance);
  }
  SECTION("JSON request, binary response") {
    const Reply reply = client.post(shapePath(shape.id, "/deform?dtype=float64"),
                                    deformBody(targets), kAcceptBinary);
    REQUIRE(reply.status == 200);
    CHECK(reply.header("Content-Type") == "application/octet-stream");
    const Eigen::MatrixX2d vertices = proto::decodeVertices(reply.body, proto::Dtype::Float64, "");
    CHECK(maxDifference(vertices, expected) <= kRigidTolerance);
  }
}

TEST_CASE("return_vertices answers with those vertices alone; the pose stays whole",
          "[http][deform][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d targets = barSwingTargets();
  const int last = shape.mesh.vertexCount() - 1;
  const std::vector<int> subset = {last, 3, 0, 3};  // any order, repeats kept
  const auto poseNow = [&] {
    return matrixOf(client.get(shapePath(shape.id)).json()["pose"]);
  };

  SECTION("JSON both ways") {
    Json body = deformBody(targets, 50, 1e-6);
    body["return_vertices"] = subset;
    const Reply reply = client.post(shapePath(shape.id, "/deform"), body);
    REQUIRE(reply.status == 200);
    const Eigen::MatrixX2d answer = matrixOf(reply.json()["vertices"]);
    REQUIRE(answer.rows() == 4);
    const Eigen::MatrixX2d pose = poseNow();
    REQUIRE(pose.rows() == shape.mesh.vertexCount());
    CHECK(maxDifference(answer, rowsOf(pose, subset)) == 0);
    CHECK(maxDifference(pose, shape.mesh.vertices) > 0.1);  // the whole shape moved
  }
  SECTION("JSON request, float32 block answer") {
    Json body = deformBody(targets, 50, 1e-6);
    body["return_vertices"] = subset;
    const Reply reply = client.post(shapePath(shape.id, "/deform?dtype=float32"), body, kAcceptBinary);
    REQUIRE(reply.status == 200);
    CHECK(reply.header("X-Vertex-Count") == "4");
    REQUIRE(reply.body.size() == 4 * 8);
    const Eigen::MatrixX2d answer = proto::decodeVertices(reply.body, proto::Dtype::Float32, "");
    CHECK(maxDifference(answer, rowsOf(poseNow(), subset)) <= kFloat32Tolerance);
  }
  SECTION("binary request, the list as a query parameter") {
    const Reply reply =
        deformBinary(client, shape.id, targets, proto::Dtype::Float64, true,
                     "&return_vertices=" + std::to_string(last) + ",3,0,3");
    REQUIRE(reply.status == 200);
    REQUIRE(reply.body.size() == 4 * 16);
    const Eigen::MatrixX2d answer = proto::decodeVertices(reply.body, proto::Dtype::Float64, "");
    CHECK(maxDifference(answer, rowsOf(poseNow(), subset)) == 0);
  }
  SECTION("another pin method") {
    Json body = {{"method", "mls-rigid"}, {"targets", Json::array()}, {"return_vertices", {0, last}}};
    for (Eigen::Index i = 0; i < targets.rows(); ++i)
      body["targets"].push_back({targets(i, 0), targets(i, 1)});
    const Reply reply = client.post(shapePath(shape.id, "/deform"), body);
    REQUIRE(reply.status == 200);
    const Eigen::MatrixX2d answer = matrixOf(reply.json()["vertices"]);
    REQUIRE(answer.rows() == 2);
    CHECK(maxDifference(answer, rowsOf(poseNow(), {0, last})) == 0);
  }
}

TEST_CASE("A bad return_vertices is refused by name and leaves the pose", "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const PinnedBar shape(client);
  const Eigen::MatrixX2d targets = barSwingTargets();
  const Json before = client.get(shapePath(shape.id)).json()["pose"];
  const int count = shape.mesh.vertexCount();

  // Sent raw: the recorded traffic must match the schemas, and these do not.
  const auto sent = [&](const Json& subset) {
    Json body = deformBody(targets);
    body["return_vertices"] = subset;
    return client.sendRaw("POST", shapePath(shape.id, "/deform"), body.dump(), "application/json");
  };
  expectError(sent({0, count}), 422, "invalid_geometry", "/return_vertices/1");
  expectError(sent({0, -1}), 400, "invalid_field", "/return_vertices/1");
  expectError(sent({0.5}), 400, "invalid_field", "/return_vertices/0");
  expectError(sent(Json::array()), 400, "invalid_field", "/return_vertices");
  expectError(sent("0,1"), 400, "invalid_field", "/return_vertices");
  for (const char* query : {"&return_vertices=0,x", "&return_vertices=", "&return_vertices=1,,2",
                            "&return_vertices=-3", "&return_vertices=99999999999"}) {
    INFO(query);
    const Reply reply = deformBinary(client, shape.id, targets, proto::Dtype::Float64, true, query);
    CHECK(reply.status == 400);
    CHECK(reply.errorField().rfind("/return_vertices", 0) == 0);
  }
  expectError(deformBinary(client, shape.id, targets, proto::Dtype::Float64, true,
                           "&return_vertices=" + std::to_string(count)),
              422, "invalid_geometry", "/return_vertices/0");
  CHECK(client.get(shapePath(shape.id)).json()["pose"] == before);
}

TEST_CASE("The pins answer says how many coarse levels there are; with some, 0 iterations still bend",
          "[http][deform]") {
  TestServer server;
  ApiClient client(server.port());
  const int ny = 25;  // 2,425 vertices, 2,375 of them free: enough for a coarse level
  const Mesh2 mesh = bar(ny);
  const std::vector<int> pins = barEndPins(ny);
  const std::string id = createShape(client, mesh);
  const Reply set = client.put(shapePath(id, "/pins"), pinsBody(pins));
  REQUIRE(set.status == 200);
  const int levels = set.json()["solver"]["coarse_levels"].get<int>();
  CHECK(levels >= 1);

  // The right end up by a tenth of the bar's length: the multi-level start
  // alone carries the middle along (up, towards where converged ARAP puts it).
  Eigen::MatrixX2d moved = rowsOf(mesh.vertices, pins);
  for (int j = ny; j < 2 * ny; ++j) moved(j, 1) += 0.4;
  const int middle = (ny / 2) * (4 * (ny - 1) + 1) + 2 * (ny - 1);
  const Reply quick = client.post(shapePath(id, "/deform"), deformBody(moved, 0));
  REQUIRE(quick.status == 200);
  CHECK(quick.json()["iterations"] == 0);
  const double startRise = matrixOf(quick.json()["vertices"])(middle, 1) - mesh.vertices(middle, 1);
  const Reply converged = client.post(shapePath(id, "/deform"), deformBody(moved, 200, 1e-9));
  const double convergedRise = matrixOf(converged.json()["vertices"])(middle, 1) - mesh.vertices(middle, 1);
  INFO("the middle rises " << startRise << " after the start alone, " << convergedRise << " converged");
  CHECK(convergedRise > 0.1);
  CHECK(startRise > 0.5 * convergedRise);
}

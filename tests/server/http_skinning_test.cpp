// Skinning over real HTTP: handles and their weights, linear blend skinning
// in each transform form, and the heat maps.
#include <catch2/catch.hpp>
#include <cmath>

#include "core/image/image.h"
#include "http_test_support.h"
#include "proto/binary.h"

using namespace deform;
using namespace deform::test;

namespace {

/// Partition of unity over the wire (JSON numbers round-trip).
constexpr double kRowSumTolerance = 1e-9;
/// Rigid motions are reproduced to this (absolute, on a bar of size 4).
constexpr double kRigidTolerance = 1e-9;
/// float32 keeps about 7 digits of weights in [0, 1].
constexpr double kFloat32Tolerance = 1e-7;

const Headers kAcceptBinary = {{"Accept", "application/octet-stream"}};

/// bar(): 17×5 vertices; the middle row is y = 0.5.
constexpr int kColumns = 17;
constexpr int kLeftMiddle = 2 * kColumns, kRightMiddle = 2 * kColumns + kColumns - 1;

Json bonesBody() {
  return {{"handles",
           {{{"type", "bone"}, {"from", {0.25, 0.5}}, {"to", {1.5, 0.5}}},
            {{"type", "bone"}, {"from", {2.5, 0.5}}, {"to", {3.75, 0.5}}}}}};
}

Eigen::MatrixXd weightsOf(const Json& body) {
  const Json& rows = body.at("weights");
  Eigen::MatrixXd W(static_cast<Eigen::Index>(rows.size()),
                    static_cast<Eigen::Index>(rows.at(0).size()));
  for (Eigen::Index i = 0; i < W.rows(); ++i)
    for (Eigen::Index j = 0; j < W.cols(); ++j) W(i, j) = rows[i][j].get<double>();
  return W;
}

/// The rotation by `angle` radians about `centre` followed by `shift`, as a 2×3 matrix.
Eigen::Matrix<double, 2, 3> rigidMatrix(double angle, const Eigen::Vector2d& centre,
                                        const Eigen::Vector2d& shift) {
  Eigen::Matrix2d R;
  R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  Eigen::Matrix<double, 2, 3> A;
  A.leftCols<2>() = R;
  A.col(2) = centre + shift - R * centre;
  return A;
}

/// A bar with point handles at the middle of both ends.
struct SkinnedBar {
  Mesh2 mesh = bar();
  std::string id;
  Json handles;

  explicit SkinnedBar(ApiClient& client,
                      const Json& body = pointHandlesBody({kLeftMiddle, kRightMiddle})) {
    id = createShape(client, mesh);
    handles = setHandles(client, id, body);
  }
};

}  // namespace

TEST_CASE("Handles on a small shape are answered at once with their weights", "[http][skinning]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const Reply reply =
      client.put(shapePath(id, "/handles"), pointHandlesBody({kLeftMiddle, kRightMiddle}));
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  REQUIRE(body["handles"].size() == 2);
  CHECK(body["handles"][0] == Json::parse(R"({"type": "point", "vertices": [34],
                                             "rest_from": [0.0, 0.5], "rest_to": [0.0, 0.5]})"));
  CHECK(body["handles"][1]["vertices"] == Json::array({kRightMiddle}));
  CHECK(body["weights"]["kkt_residual"].get<double>() >= 0);
  CHECK(body["weights"]["iterations"].get<int>() >= 0);
  CHECK(server.app().jobs().submitted() == 0);

  // A point given by position snaps to the nearest vertex.
  const Json snapped = client
                           .put(shapePath(id, "/handles"),
                                {{"handles", {{{"type", "point"}, {"point", {0.05, 0.45}}}}}})
                           .json();
  CHECK(snapped["handles"][0]["vertices"] == Json::array({kLeftMiddle}));
}

TEST_CASE("Weights over HTTP are bounded, sum to one and are 1 on their own handle",
          "[http][skinning]") {
  TestServer server;
  ApiClient client(server.port());
  const Json body = GENERATE(pointHandlesBody({kLeftMiddle, kRightMiddle}), bonesBody());
  const SkinnedBar shape(client, body);
  const Reply reply = client.get(shapePath(shape.id, "/weights"));
  REQUIRE(reply.status == 200);
  const Eigen::MatrixXd W = weightsOf(reply.json());
  REQUIRE(W.rows() == shape.mesh.vertexCount());
  REQUIRE(W.cols() == 2);
  CHECK(W.minCoeff() >= 0);
  CHECK(W.maxCoeff() <= 1);
  CHECK((W.rowwise().sum().array() - 1).abs().maxCoeff() <= kRowSumTolerance);
  for (std::size_t j = 0; j < 2; ++j)
    for (const Json& v : shape.handles["handles"][j]["vertices"]) {
      CHECK(W(v.get<int>(), static_cast<Eigen::Index>(j)) == 1);
      CHECK(W(v.get<int>(), static_cast<Eigen::Index>(1 - j)) == 0);
    }
  // Far from both handles, the middle of the bar is shared.
  CHECK(W(2 * kColumns + 8, 0) == Approx(0.5).margin(0.05));
}

TEST_CASE("Binary weights are the JSON ones, row-major, in float64 and float32",
          "[http][skinning][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const SkinnedBar shape(client);
  const Eigen::MatrixXd W = weightsOf(client.get(shapePath(shape.id, "/weights")).json());

  const Reply wide = client.get(shapePath(shape.id, "/weights"), kAcceptBinary);
  REQUIRE(wide.status == 200);
  CHECK(wide.header("Content-Type") == "application/octet-stream");
  CHECK(wide.header("X-Vertex-Count") == std::to_string(W.rows()));
  CHECK(wide.header("X-Handle-Count") == "2");
  CHECK(wide.header("X-Dtype") == "float64");
  CHECK(proto::decodeMatrix(wide.body, 2, proto::Dtype::Float64, "") == W);

  const Reply narrow = client.get(shapePath(shape.id, "/weights?dtype=float32"), kAcceptBinary);
  REQUIRE(narrow.status == 200);
  CHECK(narrow.header("X-Dtype") == "float32");
  REQUIRE(narrow.body.size() == static_cast<std::size_t>(W.size()) * 4);
  CHECK(
      (proto::decodeMatrix(narrow.body, 2, proto::Dtype::Float32, "") - W).cwiseAbs().maxCoeff() <=
      kFloat32Tolerance);
}

TEST_CASE("The shape lists its handles and their weights", "[http][skinning]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  CHECK_FALSE(client.get(shapePath(id)).json().contains("handles"));
  const Json handles = setHandles(client, id, bonesBody());
  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["handles"] == handles["handles"]);
  CHECK(shape["weights"] == handles["weights"]);
  CHECK_FALSE(shape.contains("weights_job"));

  // An empty list clears them.
  const Reply cleared = client.put(shapePath(id, "/handles"), {{"handles", Json::array()}});
  REQUIRE(cleared.status == 200);
  CHECK(cleared.json()["handles"] == Json::array());
  CHECK_FALSE(client.get(shapePath(id)).json().contains("handles"));
  CHECK(client.get(shapePath(id, "/weights")).errorCode() == "handles_not_set");
}

TEST_CASE("LBS with identity transforms returns the rest shape, in every form",
          "[http][skinning][lbs]") {
  TestServer server;
  ApiClient client(server.port());
  const SkinnedBar points(client), bones(client, bonesBody());
  const Json identity = matrixJson(Eigen::Matrix<double, 2, 3>::Identity());
  const auto rest = [&](const std::string& id, const Json& transforms) {
    const Reply reply = client.post(shapePath(id, "/deform"), lbsBody(transforms));
    INFO(transforms.dump());
    REQUIRE(reply.status == 200);
    const Json body = reply.json();
    CHECK(body["method"] == "lbs");
    CHECK(body["timing_ms"]["blend"].get<double>() >= 0);
    CHECK(body["timing_ms"]["total"].get<double>() >= body["timing_ms"]["blend"].get<double>());
    CHECK(maxDifference(matrixOf(body["vertices"]), bar().vertices) <= kRigidTolerance);
  };
  rest(points.id, {identity, identity});
  rest(points.id, {Json::object(), {{"translate", {0, 0}}, {"rotate", 0}, {"scale", 1}}});
  rest(points.id, {{{"target", {0, 0.5}}}, {{"target", {4, 0.5}}}});
  rest(bones.id, {{{"from", {0.25, 0.5}}, {"to", {1.5, 0.5}}},
                  {{"from", {2.5, 0.5}}, {"to", {3.75, 0.5}}, {"stretch", true}}});
  rest(bones.id, {identity, Json::object()});
}

TEST_CASE("One rigid transform for every handle moves the whole shape rigidly",
          "[http][skinning][lbs]") {
  TestServer server;
  ApiClient client(server.port());
  const Json body = GENERATE(pointHandlesBody({kLeftMiddle, kRightMiddle}), bonesBody());
  const SkinnedBar shape(client, body);
  const double angle = GENERATE(0.7, -2.2);
  const Eigen::Vector2d centre(2, 0.5), shift(3, -1.5);
  const Json transform = matrixJson(rigidMatrix(angle, centre, shift));
  const Reply reply = client.post(shapePath(shape.id, "/deform"), lbsBody({transform, transform}));
  REQUIRE(reply.status == 200);
  CHECK(maxDifference(matrixOf(reply.json()["vertices"]),
                      rigidMotion(shape.mesh.vertices, angle, centre, shift)) <= kRigidTolerance);
}

TEST_CASE("A point target moves its vertex there, and a dragged bone carries its vertices",
          "[http][skinning][lbs]") {
  TestServer server;
  ApiClient client(server.port());

  const SkinnedBar points(client);
  const Json moved = client
                         .post(shapePath(points.id, "/deform"),
                               lbsBody({{{"target", {0, 0.5}}}, {{"target", {3.5, 2.0}}}}))
                         .json();
  const Eigen::MatrixX2d V = matrixOf(moved["vertices"]);
  CHECK((V.row(kLeftMiddle) - Eigen::RowVector2d(0, 0.5)).norm() <= kRigidTolerance);
  CHECK((V.row(kRightMiddle) - Eigen::RowVector2d(3.5, 2.0)).norm() <= kRigidTolerance);
  // return_vertices: the same blend, those rows alone; the pose stays whole.
  Json subsetBody = lbsBody({{{"target", {0, 0.5}}}, {{"target", {3.5, 2.0}}}});
  subsetBody["return_vertices"] = {kRightMiddle, 0};
  const Eigen::MatrixX2d rows =
      matrixOf(client.post(shapePath(points.id, "/deform"), subsetBody).json()["vertices"]);
  REQUIRE(rows.rows() == 2);
  CHECK(rows.row(0) == V.row(kRightMiddle));
  CHECK(rows.row(1) == V.row(0));
  CHECK(matrixOf(client.get(shapePath(points.id)).json()["pose"]) == V);

  // The right bone swung 90° about its own `from` end: its vertices (weight 1
  // on it) move by exactly that rotation.
  const SkinnedBar bones(client, bonesBody());
  const Json reply = client
                         .post(shapePath(bones.id, "/deform"),
                               lbsBody({{{"from", {0.25, 0.5}}, {"to", {1.5, 0.5}}},
                                        {{"from", {2.5, 0.5}}, {"to", {2.5, 1.75}}}}))
                         .json();
  const Eigen::MatrixX2d B = matrixOf(reply["vertices"]);
  const Eigen::MatrixX2d expected = rigidMotion(bones.mesh.vertices, M_PI / 2,
                                                Eigen::Vector2d(2.5, 0.5), Eigen::Vector2d::Zero());
  std::vector<int> own;
  for (const Json& v : bones.handles["handles"][1]["vertices"]) own.push_back(v.get<int>());
  REQUIRE(own.size() >= 5);
  CHECK(maxDifference(rowsOf(B, own), rowsOf(expected, own)) <= kRigidTolerance);
  std::vector<int> left;
  for (const Json& v : bones.handles["handles"][0]["vertices"]) left.push_back(v.get<int>());
  CHECK(maxDifference(rowsOf(B, left), rowsOf(bones.mesh.vertices, left)) <= kRigidTolerance);

  // Similarity about the handle's rest point: a point handle stays put under
  // a pure rotation.
  const Json turned = client
                          .post(shapePath(points.id, "/deform"),
                                lbsBody({{{"rotate", 30}}, {{"rotate", -45}, {"scale", 2}}}))
                          .json();
  const Eigen::MatrixX2d T = matrixOf(turned["vertices"]);
  CHECK((T.row(kRightMiddle) - Eigen::RowVector2d(4, 0.5)).norm() <= kRigidTolerance);
}

TEST_CASE("The LBS result becomes the pose, and comes as a binary block on request",
          "[http][skinning][lbs][binary]") {
  TestServer server;
  ApiClient client(server.port());
  const SkinnedBar shape(client);
  const Json transforms = {{{"target", {0, 0.5}}}, {{"target", {4.5, 1.5}}}};
  const Json json = client.post(shapePath(shape.id, "/deform"), lbsBody(transforms)).json();
  CHECK(client.get(shapePath(shape.id)).json()["pose"] == json["vertices"]);

  const Reply binary =
      client.post(shapePath(shape.id, "/deform?dtype=float64"), lbsBody(transforms), kAcceptBinary);
  REQUIRE(binary.status == 200);
  CHECK(binary.header("Content-Type") == "application/octet-stream");
  CHECK(binary.header("X-Vertex-Count") == std::to_string(shape.mesh.vertexCount()));
  CHECK(binary.header("X-Dtype") == "float64");
  CHECK(std::stod(binary.header("X-Solve-Ms")) <= std::stod(binary.header("X-Timing-Ms")));
  CHECK(proto::decodeVertices(binary.body, proto::Dtype::Float64, "") ==
        matrixOf(json["vertices"]));

  // ARAP and LBS share the pose: an ARAP deform after it starts from there.
  setPins(client, shape.id, barEndPins());
  CHECK(client
            .post(shapePath(shape.id, "/deform"),
                  deformBody(rowsOf(shape.mesh.vertices, barEndPins())))
            .status == 200);
}

TEST_CASE("A handle's heat map is a PNG of the requested width", "[http][skinning][heatmap]") {
  TestServer server;
  ApiClient client(server.port());
  const SkinnedBar shape(client, bonesBody());
  const Reply reply = client.get(shapePath(shape.id, "/weights/1.png"));
  REQUIRE(reply.status == 200);
  CHECK(reply.header("Content-Type") == "image/png");
  const std::string signature = "\x89PNG\r\n\x1a\n";
  REQUIRE(reply.body.compare(0, signature.size(), signature) == 0);
  const ImageRgba8 image = decodeImage(reply.body);
  CHECK(image.width == 640);
  CHECK(image.height > 0);

  const Reply small =
      client.get(shapePath(shape.id, "/weights/0.png?width=200&wireframe=1&y_up=0"));
  REQUIRE(small.status == 200);
  CHECK(decodeImage(small.body).width == 200);

  // The bone, from (2.5, ½) to (3.75, ½) on the [0, 4]×[0, 1] bar, is drawn
  // as one dark line: every pixel between its end markers is dark.
  const auto rgbaAt = [&](int x, int y) { return &image.pixels[4 * (std::size_t(y) * image.width + x)]; };
  int top = -1, bottom = -1, left = image.width, right = -1;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (rgbaAt(x, y)[3] == 255 && rgbaAt(x, 0)[3] == 0 && rgbaAt(0, y)[3] == 0) {
        if (top < 0) top = y;
        bottom = y;
        left = std::min(left, x);
        right = std::max(right, x);
      }
  REQUIRE(top >= 0);
  const double scale = (right - left + 1) / 4.0;
  const int row = (top + bottom + 1) / 2;
  const int from = left + int(std::lround(2.5 * scale)), to = left + int(std::lround(3.75 * scale));
  int dark = 0;
  for (int x = from + 10; x <= to - 10; ++x) {
    const std::uint8_t* p = rgbaAt(x, row);
    dark += p[0] + p[1] + p[2] < 3 * 60;
  }
  CHECK(dark == to - from - 19);
}

// The skinning wire format without HTTP: handles, transforms, heat-map
// options and the responses.
#include "proto/skinning_codec.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "proto/binary.h"
#include "proto/codec.h"
#include "proto_test_support.h"
#include "server/methods.h"

using namespace deform;
using namespace deform::proto;
using deform::server::deformMethodSyntax;

namespace {

using test::apiErrorOf;
using test::fieldOf;

Handle pointHandle(double x, double y) {
  Handle handle;
  handle.vertices = {0};
  handle.restFrom = handle.restTo = Eigen::Vector2d(x, y);
  return handle;
}

Handle boneHandle(Eigen::Vector2d from, Eigen::Vector2d to) {
  Handle handle;
  handle.type = HandleType::Bone;
  handle.vertices = {1, 2};
  handle.restFrom = from;
  handle.restTo = to;
  return handle;
}

}  // namespace

TEST_CASE("Handle requests parse each form and name what is wrong", "[proto][skinning]") {
  const std::vector<HandleSpec> specs = parseHandlesRequest(Json::parse(R"({"handles": [
      {"type": "point", "vertex": 3}, {"type": "point", "point": [1, 2]},
      {"type": "bone", "from": [0, 1], "to": [2, 1]}]})"));
  REQUIRE(specs.size() == 3);
  CHECK(specs[0].type == HandleType::Point);
  CHECK(specs[0].vertex == 3);
  CHECK(specs[1].point == Eigen::Vector2d(1, 2));
  CHECK(specs[2].type == HandleType::Bone);
  CHECK(specs[2].from == Eigen::Vector2d(0, 1));
  CHECK(specs[2].to == Eigen::Vector2d(2, 1));
  CHECK(parseHandlesRequest(Json::parse(R"({"handles": []})")).empty());

  const auto field = [](const char* text) {
    return fieldOf(apiErrorOf([&] { parseHandlesRequest(Json::parse(text)); }));
  };
  CHECK(field(R"({})") == "/handles");
  CHECK(field(R"({"handles": [1]})") == "/handles/0");
  CHECK(field(R"({"handles": [{"type": "bone", "from": [0, 0], "to": [1]}]})") == "/handles/0/to");
  CHECK(field(R"({"handles": [{"type": "point", "vertex": 1.5}]})") == "/handles/0/vertex");
  CHECK(field(R"({"handles": [{"type": "point", "vertex": 1e12}]})") == "/handles/0/vertex");

  Json many = {{"handles", Json::array()}};
  for (int i = 0; i <= kMaxHandles; ++i)
    many["handles"].push_back({{"type", "point"}, {"vertex", i}});
  CHECK(apiErrorOf([&] { parseHandlesRequest(many); }).status == 413);
}

TEST_CASE("Transforms parse each form and fit the handles' types", "[proto][skinning][lbs]") {
  const std::vector<TransformSpec> specs = parseTransforms(Json::parse(R"([
      [[1, 2, 3], [4, 5, 6]], {"translate": [1, 0], "rotate": 90, "scale": 2}, {},
      {"target": [5, 5]}, {"from": [0, 0], "to": [0, 2], "stretch": true}])"),
                                                           "/transforms");
  REQUIRE(specs.size() == 5);
  CHECK(specs[0].form == TransformSpec::Form::Matrix);
  CHECK(specs[0].matrix(1, 2) == 6);
  CHECK(specs[1].form == TransformSpec::Form::Similarity);
  CHECK(specs[1].degrees == 90);
  CHECK(specs[2].form == TransformSpec::Form::Similarity);
  CHECK(specs[2].scale == 1);
  CHECK(specs[3].form == TransformSpec::Form::Target);
  CHECK(specs[4].form == TransformSpec::Form::Bone);
  CHECK(specs[4].stretch);

  const std::vector<Handle> handles = {pointHandle(1, 1), pointHandle(1, 1), pointHandle(3, 3),
                                       pointHandle(2, 2), boneHandle({0, 0}, {1, 0})};
  const std::vector<Affine2> T = handleTransforms(specs, handles);
  const auto apply = [](const Affine2& A, Eigen::Vector2d x) -> Eigen::Vector2d {
    return A.leftCols<2>() * x + A.col(2);
  };
  CHECK(T[0] == specs[0].matrix);
  // About (1, 1): the rest point stays and then moves by `translate`.
  CHECK((apply(T[1], {1, 1}) - Eigen::Vector2d(2, 1)).norm() < 1e-12);
  CHECK((apply(T[1], {2, 1}) - Eigen::Vector2d(2, 3)).norm() < 1e-12);
  CHECK(T[2] == Affine2::Identity());
  CHECK((apply(T[3], {2, 2}) - Eigen::Vector2d(5, 5)).norm() < 1e-12);
  // The rest bone (0,0)→(1,0) dragged to (0,0)→(0,2), stretched: (1,0) ↦ (0,2).
  CHECK((apply(T[4], {1, 0}) - Eigen::Vector2d(0, 2)).norm() < 1e-12);

  const auto field = [](const char* text) {
    return fieldOf(apiErrorOf([&] { parseTransforms(Json::parse(text), "/transforms"); }));
  };
  CHECK(field(R"({})") == "/transforms");
  CHECK(field(R"([[[1, 0, 0]]])") == "/transforms/0");
  CHECK(field(R"([{"target": [0, 0], "from": [0, 0]}])") == "/transforms/0");
  CHECK(field(R"([{"to": [0, 0]}])") == "/transforms/0/from");
  CHECK(field(R"([{"from": [0, 0], "to": [1, 0], "stretch": 1}])") == "/transforms/0/stretch");
  CHECK(field(R"([{"scale": -1}])") == "/transforms/0/scale");

  const ApiError count = apiErrorOf([&] { handleTransforms({specs[0]}, handles); });
  CHECK(count.status == 422);
  CHECK(fieldOf(count) == "/transforms");
  const ApiError kind = apiErrorOf([&] { handleTransforms({specs[4]}, {pointHandle(0, 0)}); });
  CHECK(kind.status == 422);
  CHECK(fieldOf(kind) == "/transforms/0");
  CHECK(fieldOf(apiErrorOf([&] {
          handleTransforms({specs[3]}, {boneHandle({0, 0}, {1, 0})});
        })) == "/transforms/0");
}

TEST_CASE("LBS deform requests need transforms and JSON", "[proto][skinning][lbs]") {
  const DeformRequest request = parseDeformRequest(
      Json::parse(R"({"method": "lbs", "transforms": [{}]})"), deformMethodSyntax());
  CHECK(request.method == "lbs");
  CHECK(request.transforms.size() == 1);
  CHECK(fieldOf(apiErrorOf([] {
          parseDeformRequest(Json::parse(R"({"method": "lbs"})"), deformMethodSyntax());
        })) == "/transforms");
  CHECK(apiErrorOf([] {
          parseBinaryDeformRequest("", {{"method", "lbs"}}, deformMethodSyntax());
        }).status == 415);
}

TEST_CASE("Heat-map options come from the query with checked ranges", "[proto][skinning]") {
  const HeatmapOptions defaults = parseHeatmapOptions(std::nullopt, std::nullopt, std::nullopt);
  CHECK(defaults.width == 640);
  CHECK_FALSE(defaults.wireframe);
  CHECK(defaults.yUp);
  const HeatmapOptions set = parseHeatmapOptions("100", "true", "0");
  CHECK(set.width == 100);
  CHECK(set.wireframe);
  CHECK_FALSE(set.yUp);
  for (const char* width : {"15", "4097", "1.5", "abc", ""})
    CHECK(fieldOf(apiErrorOf([&] {
            parseHeatmapOptions(std::string(width), std::nullopt, std::nullopt);
          })) == "/width");
  CHECK(fieldOf(apiErrorOf([] { parseHeatmapOptions(std::nullopt, "yes", std::nullopt); })) ==
        "/wireframe");
}

TEST_CASE("Skinning responses use the contract's field names", "[proto][skinning]") {
  const std::vector<Handle> handles = {pointHandle(1, 2), boneHandle({0, 0}, {3, 0})};
  const Json response = handlesResponse(handles, {1e-7, 12, true, 3.5});
  CHECK(
      response["handles"][0] ==
      Json::parse(
          R"({"type": "point", "vertices": [0], "rest_from": [1.0, 2.0], "rest_to": [1.0, 2.0]})"));
  CHECK(response["handles"][1]["type"] == "bone");
  CHECK(response["weights"] ==
        Json::parse(
            R"({"kkt_residual": 1e-7, "iterations": 12, "converged": true, "milliseconds": 3.5})"));

  const Json done = jobResponse("j", JobStatus::Done, 1, &response, nullptr);
  CHECK(done["status"] == "done");
  CHECK(done["result"] == response);
  CHECK_FALSE(done.contains("error"));
  const Json error = errorBody("superseded", "newer");
  const Json failed = jobResponse("j", JobStatus::Failed, 0.5, nullptr, &error);
  CHECK(failed["error"]["code"] == "superseded");
  CHECK(jobResponse("j", JobStatus::Running, 0, nullptr, nullptr)["status"] == "running");

  Eigen::MatrixXd W(2, 2);
  W << 1, 0, 0.25, 0.75;
  CHECK(weightsResponse(W)["weights"] == Json::parse("[[1.0, 0.0], [0.25, 0.75]]"));
  CHECK(decodeMatrix(encodeMatrix(W, Dtype::Float64), 2, Dtype::Float64, "") == W);
  CHECK(apiErrorOf([] { decodeMatrix(std::string(24, '\0'), 2, Dtype::Float64, "/w"); }).status ==
        400);

  Eigen::MatrixX2d V(1, 2);
  V << 1, 2;
  const Json lbs = lbsDeformResponse("lbs", V, 0.5, 1.5);
  CHECK(lbs["method"] == "lbs");
  CHECK(lbs["timing_ms"] == Json::parse(R"({"blend": 0.5, "total": 1.5})"));
}

// Small requests that would cost a lot: duplicate keys, huge arrays, mesh
// texts past the limits. Each is refused while it is read.
#include <catch2/catch.hpp>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/mesh_io.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "proto/json_text.h"

using namespace deform;
using namespace deform::proto;

namespace {

ApiError apiErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ApiError& e) {
    return e;
  }
  FAIL("no ApiError was thrown");
  return ApiError(0, "", "");
}

}  // namespace

TEST_CASE("A JSON member given twice is a 400 naming it", "[json][hostile]") {
  const ApiError e = apiErrorOf([] { parseJson(R"({"pins": [{"vertex": 1, "vertex": 2}]})"); });
  CHECK(e.status == 400);
  CHECK(e.code == "invalid_field");
  CHECK(e.field == std::optional<std::string>("/pins/0/vertex"));
  CHECK(apiErrorOf([] { parseJson(R"({"a": 1, "a": 1})"); }).field ==
        std::optional<std::string>("/a"));
  // The same key in different objects is fine.
  CHECK(parseJson(R"({"a": {"b": 1}, "c": {"b": 2}})")["c"]["b"] == 2);
}

TEST_CASE("A JSON array past 4 million elements stops the parse with 413", "[json][hostile]") {
  std::string rows = "{\"mesh\": {\"vertices\": [";
  rows.reserve(4'000'100 * 6);
  for (int i = 0; i < 4'000'001; ++i) rows += i ? ",[0,0]" : "[0,0]";
  rows += "]}}";
  const ApiError e = apiErrorOf([&] { parseJson(rows); });
  CHECK(e.status == 413);
  CHECK(e.field == std::optional<std::string>("/mesh/vertices/4000000"));
}

TEST_CASE("OBJ and OFF texts past the limits are refused while they are read", "[io][hostile]") {
  MeshTextLimits limits;
  limits.maxVertices = 3;
  limits.maxTriangles = 1;
  CHECK_NOTHROW(readObj("v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n", limits));
  CHECK_THROWS_AS(readObj("v 0 0\nv 1 0\nv 0 1\nv 1 1\nf 1 2 3\n", limits), TooLarge);
  CHECK_THROWS_AS(readObj("v 0 0\nv 1 0\nv 0 1\nf 1 2 3\nf 1 3 2\n", limits), TooLarge);
  // OFF says its counts first: a header declaring too many is enough.
  CHECK_THROWS_AS(readOff("OFF\n30000000 1 0\n", limits), TooLarge);
  // Through the wire format, a 413 at the text.
  const ApiError obj = apiErrorOf([&] {
    parseCreateShapeRequest(Json{{"obj", "v 0 0\nv 1 0\nv 0 1\nv 1 1\nf 1 2 3\n"}}, limits);
  });
  CHECK(obj.status == 413);
  CHECK(obj.field == std::optional<std::string>("/obj"));
  const ApiError mesh = apiErrorOf([&] {
    parseCreateShapeRequest(
        Json{{"mesh", {{"vertices", {{0, 0}, {1, 0}, {0, 1}, {1, 1}}}, {"triangles", {{0, 1, 2}}}}}},
        limits);
  });
  CHECK(mesh.status == 413);
  CHECK(mesh.field == std::optional<std::string>("/mesh/vertices"));
}

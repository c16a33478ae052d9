// The wire format without HTTP: JSON and binary parsing with field pointers,
// serializers, the error mapping and the embedded documents.
#include "proto/codec.h"

#include <catch2/catch.hpp>
#include <cstring>
#include <limits>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "proto/binary.h"
#include "proto/documents.h"
#include "proto/errors.h"
#include "proto/image_codec.h"
#include "proto/json_fields.h"
#include "proto/pose_codec.h"
#include "proto_test_support.h"
#include "server/methods.h"

using namespace deform;
using namespace deform::proto;
using deform::server::deformMethodSyntax;

namespace {

using test::apiErrorOf;
using test::fieldOf;

}  // namespace

TEST_CASE("parseJson names the overflowing number and the position of a syntax error", "[proto]") {
  const ApiError overflow =
      apiErrorOf([] { parseJson(R"({"targets": [[0, 0], [1, 2], [3, 4], [5, 1e999]]})"); });
  CHECK(overflow.status == 422);
  CHECK(fieldOf(overflow) == "/targets/3/1");

  const ApiError nested = apiErrorOf([] { parseJson(R"({"a/b": {"c~": -1e400}})"); });
  CHECK(fieldOf(nested) == "/a~1b/c~0");

  const ApiError syntax = apiErrorOf([] { parseJson("{\"mesh\": \n [1, }"); });
  CHECK(syntax.status == 400);
  CHECK(syntax.code == "malformed_json");
  CHECK(fieldOf(syntax) == "");
  CHECK(std::string(syntax.what()).find("line 2") != std::string::npos);

  const Json parsed = parseJson(R"({"a": [1, 2.5, "x", null, true, {"b": []}]})");
  CHECK(parsed == Json::parse(R"({"a": [1, 2.5, "x", null, true, {"b": []}]})"));
}

TEST_CASE("Vertices and triangles are parsed with pointers to bad elements", "[proto]") {
  const Eigen::MatrixX2d V = parseVertices(Json::parse("[[0, 1], [2.5, -3]]"), "/v");
  CHECK(V.rows() == 2);
  CHECK(V(1, 0) == 2.5);
  CHECK(V(1, 1) == -3);
  CHECK(fieldOf(apiErrorOf([] { parseVertices(Json::parse("{}"), "/v"); })) == "/v");
  CHECK(fieldOf(apiErrorOf([] { parseVertices(Json::parse("[[0, 1], [2]]"), "/v"); })) == "/v/1");
  CHECK(fieldOf(apiErrorOf([] { parseVertices(Json::parse("[[0, true]]"), "/v"); })) == "/v/0/1");

  const Eigen::MatrixX3i F = parseTriangles(Json::parse("[[0, 1, 2], [2, 1, 3]]"), "/t");
  CHECK(F(1, 2) == 3);
  CHECK(fieldOf(apiErrorOf([] { parseTriangles(Json::parse("[[0, 1, 2.0]]"), "/t"); })) ==
        "/t/0/2");
  CHECK(fieldOf(apiErrorOf([] { parseTriangles(Json::parse("[[0, 1]]"), "/t"); })) == "/t/0");
  const ApiError huge =
      apiErrorOf([] { parseTriangles(Json::parse("[[0, 1, 2], [0, 1, 9999999999]]"), "/t"); });
  CHECK(huge.status == 422);
  CHECK(fieldOf(huge) == "/t/1");
}

TEST_CASE("Create requests take exactly one of mesh, obj and off", "[proto]") {
  const CreateShapeRequest mesh = parseCreateShapeRequest(
      Json::parse(R"({"mesh": {"vertices": [[0,0],[1,0],[0,1]], "triangles": [[0,1,2]]}})"));
  CHECK(mesh.source == MeshSource::Json);
  CHECK(mesh.name == kDefaultShapeName);
  CHECK(mesh.mesh.vertexCount() == 3);

  const CreateShapeRequest obj = parseCreateShapeRequest(
      Json::parse(R"({"obj": "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n", "name": "t"})"));
  CHECK(obj.source == MeshSource::Obj);
  CHECK(obj.name == "t");
  CHECK(obj.mesh.triangleCount() == 1);

  CHECK(fieldOf(apiErrorOf(
            [] { parseCreateShapeRequest(Json::parse(R"({"obj": "", "off": ""})")); })) == "/off");
  CHECK(fieldOf(apiErrorOf([] {
          parseCreateShapeRequest(Json::parse(R"({"mesh": {"vertices": []}})"));
        })) == "/mesh/triangles");
  CHECK(fieldOf(apiErrorOf([] { parseCreateShapeRequest(Json::parse(R"({"obj": 3})")); })) ==
        "/obj");
  CHECK(fieldOf(apiErrorOf([] {
          parseCreateShapeRequest(
              Json::parse(R"({"obj": "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n", "name": 7})"));
        })) == "/name");
}

TEST_CASE("Mesh validation errors land under the request's mesh", "[proto]") {
  const InvalidInput error("degenerate triangle", "triangles/4");
  CHECK(fieldOf(meshError(error, MeshSource::Json)) == "/mesh/triangles/4");
  const ApiError text = meshError(error, MeshSource::Off);
  CHECK(fieldOf(text) == "/off");
  CHECK(std::string(text.what()).find("triangles/4") != std::string::npos);
}

TEST_CASE("Pin requests take a vertex or a point per pin", "[proto]") {
  const auto pins =
      parsePinsRequest(Json::parse(R"({"pins": [{"vertex": 3}, {"point": [1.5, 2]}]})"));
  REQUIRE(pins.size() == 2);
  CHECK(pins[0].vertex == 3);
  CHECK_FALSE(pins[0].point);
  CHECK(*pins[1].point == Eigen::Vector2d(1.5, 2));
  CHECK(parsePinsRequest(Json::parse(R"({"pins": []})")).empty());
  CHECK(fieldOf(apiErrorOf([] { parsePinsRequest(Json::parse(R"({"pins": [{}]})")); })) ==
        "/pins/0");
  CHECK(fieldOf(apiErrorOf([] {
          parsePinsRequest(Json::parse(R"({"pins": [{"vertex": 1}, {"point": [1, "2"]}]})"));
        })) == "/pins/1/point/1");
  CHECK(fieldOf(apiErrorOf([] { parsePinsRequest(Json::parse(R"({})")); })) == "/pins");
}

TEST_CASE("Deform requests have defaults and checked parameters", "[proto]") {
  const DeformRequest defaults = parseDeformRequest(
      Json::parse(R"({"method": "arap", "targets": [[0, 0]]})"), deformMethodSyntax());
  CHECK(defaults.method == "arap");
  CHECK(defaults.targets.rows() == 1);
  CHECK(defaults.options.maxIterations == 10);
  CHECK(defaults.options.tolerance == 1e-3);
  CHECK(defaults.options.energy == ArapEnergy::Elements);
  CHECK(defaults.options.acceleration == ArapSolveOptions{}.acceleration);

  const DeformRequest full =
      parseDeformRequest(Json::parse(
                             R"({"method": "arap", "targets": [], "iterations": 0, "tolerance": 0,
          "energy_type": "spokes", "acceleration": "none"})"),
                         deformMethodSyntax());
  CHECK(full.options.maxIterations == 0);
  CHECK(full.options.tolerance == 0);
  CHECK(full.options.energy == ArapEnergy::Spokes);
  CHECK(full.options.acceleration == ArapAcceleration::None);

  const auto field = [](const char* text) {
    return fieldOf(
        apiErrorOf([&] { parseDeformRequest(Json::parse(text), deformMethodSyntax()); }));
  };
  CHECK(field(R"({"targets": []})") == "/method");
  CHECK(field(R"({"method": "mls", "targets": []})") == "/method");
  CHECK(field(R"({"method": "arap"})") == "/targets");
  CHECK(field(R"({"method": "arap", "targets": [], "iterations": 10001})") == "/iterations");
  CHECK(field(R"({"method": "arap", "targets": [], "iterations": 2.5})") == "/iterations");
  CHECK(field(R"({"method": "arap", "targets": [], "tolerance": -1})") == "/tolerance");
  CHECK(field(R"({"method": "arap", "targets": [], "energy_type": "edges"})") == "/energy_type");
  CHECK(field(R"({"method": "arap", "targets": [], "acceleration": 1})") == "/acceleration");
}

TEST_CASE("Binary deform requests read their parameters from the query", "[proto][binary]") {
  Eigen::MatrixX2d targets(2, 2);
  targets << 1, 2, 3, 4;
  const QueryParams query = {{"method", "arap"},
                             {"iterations", "25"},
                             {"tolerance", "0.5"},
                             {"energy_type", "spokes"},
                             {"dtype", "float32"}};
  const DeformRequest request = parseBinaryDeformRequest(encodeVertices(targets, Dtype::Float32),
                                                         query, deformMethodSyntax());
  CHECK(request.targets == targets);
  CHECK(request.options.maxIterations == 25);
  CHECK(request.options.tolerance == 0.5);
  CHECK(request.options.energy == ArapEnergy::Spokes);

  const std::string block = encodeVertices(targets, Dtype::Float64);
  CHECK(fieldOf(apiErrorOf([&] {
          parseBinaryDeformRequest(block, {{"method", "arap"}, {"iterations", "ten"}},
                                   deformMethodSyntax());
        })) == "/iterations");
  CHECK(fieldOf(apiErrorOf([&] { parseBinaryDeformRequest(block, {}, deformMethodSyntax()); })) ==
        "/method");
}

TEST_CASE("Vertex blocks are little-endian, row-major and round-trip", "[proto][binary]") {
  Eigen::MatrixX2d V(2, 2);
  V << 0, 0, 1.5, 1;
  // The example of the OpenAPI document: (0, 0) and (1.5, 1) as float32.
  const unsigned char expected[] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xc0, 0x3f, 0, 0, 0x80, 0x3f};
  const std::string block = encodeVertices(V, Dtype::Float32);
  REQUIRE(block.size() == sizeof expected);
  CHECK(std::memcmp(block.data(), expected, sizeof expected) == 0);

  Eigen::MatrixX2d W(3, 2);
  W << 0.1, -1e300, 3.0, std::numeric_limits<double>::denorm_min(), -0.0, 7;
  CHECK(decodeVertices(encodeVertices(W, Dtype::Float64), Dtype::Float64, "/t") == W);
  CHECK(decodeVertices("", Dtype::Float64, "/t").rows() == 0);

  const ApiError size =
      apiErrorOf([] { decodeVertices(std::string(12, '\0'), Dtype::Float64, "/t"); });
  CHECK(size.status == 400);
  CHECK(fieldOf(size) == "/t");
  Eigen::MatrixX2d bad = W;
  bad(2, 0) = std::numeric_limits<double>::quiet_NaN();
  const ApiError nan = apiErrorOf(
      [&] { decodeVertices(encodeVertices(bad, Dtype::Float64), Dtype::Float64, "/t"); });
  CHECK(nan.status == 422);
  CHECK(fieldOf(nan) == "/t/2/0");
  CHECK(parseDtype(std::nullopt) == Dtype::Float64);
  CHECK(fieldOf(apiErrorOf([] { parseDtype(std::string("int8")); })) == "/dtype");
}

TEST_CASE("Responses are serialized with the contract's field names", "[proto]") {
  Mesh2 mesh = makeGrid(3, 2, 0, 0, 2, 1);
  MeshReport report = validateMesh(mesh);
  const std::string id = "0123456789abcdef0123456789abcdef", name = "grid";
  const ShapeInfo info{id, name, mesh, report};

  const Json created = createShapeResponse(info);
  CHECK(created["id"] == id);
  CHECK(created["vertex_count"] == 6);
  CHECK(created["triangle_count"] == 4);
  CHECK(created["components"] == 1);
  CHECK(created["flipped_components"] == Json::array());
  CHECK(created["unreferenced_vertices"] == Json::array());

  const Json shape = shapeResponse(info, vertexPins({5}), mesh.vertices);
  CHECK(shape["pins"] == Json::parse(R"([{"vertex": 5, "rest": [2.0, 1.0]}])"));
  CHECK(shape["pose"].size() == 6);
  CHECK(shape["mesh"]["triangles"][0].size() == 3);

  const Json cleared = pinsResponse(mesh, {}, nullptr);
  CHECK(cleared["solver"]["backend"] == "none");

  ArapResult result;
  result.vertices = mesh.vertices;
  result.energy = {2, 1};
  result.iterations = 2;
  result.timing.total = 3;
  result.timing.local = 1;
  result.timing.global = 1.5;
  result.timing.initialGuess = 0.25;
  const Json deformed = deformResponse("arap", result, 4);
  CHECK(deformed["energy"] == Json::array({2.0, 1.0}));
  CHECK(deformed["converged"] == false);
  CHECK(deformed["timing_ms"]["solve"] == 3.0);
  CHECK(deformed["timing_ms"]["initial_guess"] == 0.25);
  CHECK(deformed["timing_ms"]["total"] == 4.0);
}

TEST_CASE("Every exception maps to a status and the error shape", "[proto][errors]") {
  const auto reply = [](auto exception) {
    return describeError(std::make_exception_ptr(exception));
  };
  const ErrorReply api = reply(ApiError(409, "pins_not_set", "no pins"));
  CHECK(api.status == 409);
  CHECK(api.body == Json::parse(R"({"error": {"code": "pins_not_set", "message": "no pins"}})"));

  const ErrorReply invalid = reply(InvalidInput("outside", "pins/0/point"));
  CHECK(invalid.status == 422);
  CHECK(invalid.body["error"]["code"] == "invalid_geometry");
  CHECK(invalid.body["error"]["field"] == "/pins/0/point");

  CHECK(reply(NumericalFailure("pivot")).body["error"]["code"] == "numerical_failure");
  CHECK(reply(std::runtime_error("bug")).status == 500);
  CHECK(reply(42).status == 500);
  CHECK(reply(42).body["error"]["code"] == "internal");
  const ErrorReply parse = reply(Json::parse_error::create(101, 1, "unexpected end", nullptr));
  CHECK(parse.status == 400);
  CHECK(parse.body["error"]["code"] == "malformed_json");
}

TEST_CASE("locatedUnder puts core locations under a request prefix", "[proto][errors]") {
  const ApiError e = apiErrorOf([] {
    locatedUnder("/pins", []() -> int { throw InvalidInput("outside the shape", "2/point"); });
  });
  CHECK(e.status == 422);
  CHECK(fieldOf(e) == "/pins/2/point");
  CHECK(locatedUnder("/x", [] { return 7; }) == 7);
}

TEST_CASE("The OpenAPI document and all schemas are embedded", "[proto][documents]") {
  const auto openapi = document("openapi.json");
  REQUIRE(openapi);
  CHECK(Json::parse(*openapi).contains("paths"));
  for (const char* name : {"error", "mesh", "vertices", "health", "create_shape_request",
                           "create_shape_response", "shape", "shape_list", "pins_request",
                           "pins_response", "deform_request", "deform_response"}) {
    INFO(name);
    const auto schema = document(std::string("schemas/") + name + ".json");
    REQUIRE(schema);
    CHECK(Json::parse(*schema)["$id"] == std::string(name) + ".json");
  }
  CHECK_FALSE(document("schemas/nope.json"));
  CHECK(documentNames().front() == "openapi.json");
}

TEST_CASE("A deform answer with no iteration holds its pose's energy", "[proto]") {
  ArapResult result;
  result.vertices = Eigen::MatrixX2d::Zero(3, 2);
  result.initialEnergy = 0.375;
  const Json converged = deformResponse("arap", result, 1);
  CHECK(converged["iterations"] == 0);
  CHECK(converged["energy"] == Json::array({0.375}));
  CHECK(finalEnergy(result) == 0.375);

  result.energy = {0.25, 0.125};
  result.iterations = 2;
  CHECK(deformResponse("arap", result, 1)["energy"] == Json::array({0.25, 0.125}));
  CHECK(finalEnergy(result) == 0.125);
}

TEST_CASE("nearestName suggests only names close to the one given", "[proto]") {
  using fields::nearestName;
  const auto deform = {"method", "targets", "iterations", "tolerance", "energy_type"};
  CHECK(nearestName("target", deform) == "targets");
  CHECK(nearestName("iteration", deform) == "iterations");
  CHECK(nearestName("Iterations", deform) == "iterations");
  CHECK(nearestName("tolerence", deform) == "tolerance");
  CHECK(nearestName("mehtod", deform) == "method");
  CHECK(nearestName("iter", deform) == "iterations");
  CHECK(nearestName("energy", deform) == "energy_type");
  CHECK(nearestName("rotation", {"translate", "rotate", "scale"}) == "rotate");
  CHECK_FALSE(nearestName("colour", deform).has_value());
  CHECK_FALSE(nearestName("to", {"type", "vertex", "point"}).has_value());
  CHECK_FALSE(nearestName("", deform).has_value());
  CHECK_FALSE(nearestName(std::string(100, 't'), deform).has_value());
}

TEST_CASE("requireKnownMembers names the first unknown member by an escaped pointer", "[proto]") {
  const auto check = [](const char* body) {
    return apiErrorOf([&] {
      fields::requireKnownMembers(Json::parse(body), "/pins/2", "a pin", {"vertex", "point"});
    });
  };
  fields::requireKnownMembers(Json::parse(R"({"vertex": 1})"), "", "a pin", {"vertex", "point"});
  fields::requireKnownMembers(Json::array(), "", "a pin", {"vertex"});

  const ApiError typo = check(R"({"vertx": 1})");
  CHECK(typo.status == 400);
  CHECK(typo.code == "invalid_field");
  CHECK(fieldOf(typo) == "/pins/2/vertx");
  CHECK(std::string(typo.what()) ==
        "\"vertx\" is not a known member of a pin; did you mean \"vertex\"?");

  const ApiError unknown = check(R"({"point": [0, 0], "weight": 1, "colour": 2})");
  CHECK(fieldOf(unknown) == "/pins/2/colour");  // members are sorted
  CHECK(std::string(unknown.what()) ==
        "\"colour\" is not a known member of a pin (known: \"vertex\", \"point\")");

  CHECK(fieldOf(check(R"({"a/b~": 1})")) == "/pins/2/a~1b~0");
  CHECK(fieldOf(check(R"({"": 1})")) == "/pins/2/");

  // A long name is cut in the message at a character boundary, whole in the pointer.
  std::string name = std::string(63, 'x') + "é" + std::string(100, 'y');
  const ApiError longName = check(Json{{name, 1}}.dump().c_str());
  CHECK(fieldOf(longName) == "/pins/2/" + name);
  const std::string message = longName.what();
  CHECK(message.rfind("\"" + std::string(63, 'x') + "…\" is not a known member", 0) == 0);
  CHECK_NOTHROW(Json(message).dump());
}

TEST_CASE("Every request parser rejects a member its schema does not have", "[proto]") {
  const auto field = [](auto&& parse, const char* body) {
    return fieldOf(apiErrorOf([&] { parse(Json::parse(body)); }));
  };
  const auto shape = [](const Json& b) { parseCreateShapeRequest(b); };
  const auto pins = [](const Json& b) { parsePinsRequest(b); };
  const auto deform = [](const Json& b) { parseDeformRequest(b, deformMethodSyntax()); };
  const auto handles = [](const Json& b) { parseHandlesRequest(b); };
  const auto pose = [](const Json& b) { parseStorePoseRequest(b); };
  const auto interpolate = [](const Json& b) { parseInterpolateRequest(b, {}); };
  const auto render = [](const Json& b) { parseRenderRequest(b); };
  const auto cutout = [](const Json& b) { parseCutoutParameters(b); };
  const auto warp = [](const Json& b) { parseWarpParameters(b); };

  CHECK(field(shape, R"({"obj": "v 0 0", "nam": "x"})") == "/nam");
  CHECK(field(shape, R"({"mesh": {"vertices": [], "triangles": [], "faces": []}})") ==
        "/mesh/faces");
  CHECK(field(pins, R"({"pins": [], "clear": true})") == "/clear");
  CHECK(field(pins, R"({"pins": [{"vertex": 0}, {"pont": [0, 0]}]})") == "/pins/1/pont");
  CHECK(field(deform, R"({"method": "arap", "target": [[0, 0]]})") == "/target");
  CHECK(field(deform, R"({"method": "arap", "targets": [[0, 0]], "iteration": 3})") ==
        "/iteration");
  CHECK(field(deform, R"({"method": "lbs", "transforms": [{"target": [0, 0], "z": 1}]})") ==
        "/transforms/0/z");
  CHECK(field(handles, R"({"handles": [{"type": "bone", "from": [0, 0], "to": [1, 0],
                                        "stretch": true}]})") == "/handles/0/stretch");
  CHECK(field(handles, R"({"handles": [{"type": "point", "point": [0, 0], "from": [0, 0]}]})") ==
        "/handles/0/from");
  CHECK(field(handles, R"({"handles": [{"type": "bone", "from": [0, 0], "to": [1, 0],
                                        "point": [0, 0]}]})") == "/handles/0/point");
  CHECK(field(pose, R"({"name": "A", "vertex": []})") == "/vertex");
  CHECK(field(interpolate, R"({"from": "rest", "to": "current", "t": 1, "loop": true})") ==
        "/loop");
  CHECK(field(interpolate, R"({"from": "rest", "to": {"vertices": [], "t": 1}, "t": 1})") ==
        "/to/t");
  CHECK(field(render, R"({"widht": 10})") == "/widht");
  CHECK(field(render, R"({"viewport": {"box": [0, 0, 1, 1], "fit": true}})") == "/viewport/fit");
  CHECK(field(cutout, R"({"density": "fine", "max_aera": 4})") == "/max_aera");
  CHECK(field(warp, R"({"rest": [[0, 0]], "targets": [[0, 0]], "cellsize": 4})") == "/cellsize");

  // Unknown query parameters of a binary deform, "dtype" being one of its own.
  const std::string block = encodeVertices(Eigen::MatrixX2d::Zero(1, 2), Dtype::Float64);
  const ApiError binary = apiErrorOf([&] {
    parseBinaryDeformRequest(block, {{"method", "arap"}, {"tolerence", "0"}}, deformMethodSyntax());
  });
  CHECK(fieldOf(binary) == "/tolerence");
  CHECK(std::string(binary.what()).find("did you mean \"tolerance\"?") != std::string::npos);
  CHECK(parseBinaryDeformRequest(block, {{"method", "arap"}, {"dtype", "float64"}},
                                 deformMethodSyntax())
            .targets.rows() == 1);
}

TEST_CASE("A colour needs no '#', in either case, with or without alpha", "[proto]") {
  using Colour = std::array<std::uint8_t, 4>;
  CHECK(parseColour(Json("ff8000"), "/background") == Colour{255, 128, 0, 255});
  CHECK(parseColour(Json("#ff8000"), "/background") == Colour{255, 128, 0, 255});
  CHECK(parseColour(Json("FF800080"), "/background") == Colour{255, 128, 0, 128});
  // A query's all-digit colour stays text, not the number 0.
  const Json params = parametersObject({{"background", "000000"}, {"width", "10"}}, {"background"});
  CHECK(params["background"] == "000000");
  CHECK(params["width"] == 10);
  CHECK(parseRenderRequest(params).options.background == Colour{0, 0, 0, 255});
  CHECK(fieldOf(apiErrorOf([] { parseColour(Json("fff"), "/background"); })) == "/background");
}

TEST_CASE("An interpolation's core locations become pointers into its request", "[codec]") {
  CHECK(interpolationPointer("from/3") == "/from/vertices/3");
  CHECK(interpolationPointer("from") == "/from");
  CHECK(interpolationPointer("to/0") == "/to/vertices/0");
  CHECK(interpolationPointer("to") == "/to");
  CHECK(interpolationPointer("anchorVertex") == "/anchor");
  CHECK(interpolationPointer("t") == "/t");
  // A triangle degenerate in the first pose.
  CHECK(interpolationPointer("triangles/7") == "/from");
}

TEST_CASE("A pin method's errors point at the targets, naming the method", "[codec]") {
  const auto failing = [](const char* location) {
    return apiErrorOf([&] {
      locatedAsPinMethod("tps",
                         [&]() -> int { throw InvalidInput("two pins coincide", location); });
    });
  };
  const ApiError control = failing("rest/2");
  CHECK(control.status == 422);
  CHECK(fieldOf(control) == "/targets/2");
  CHECK(std::string(control.what()) == "tps: two pins coincide (the pins are its control points)");
  CHECK(fieldOf(failing("targets/1")) == "/targets/1");
  CHECK(fieldOf(failing("rest")) == "/targets");
  CHECK(fieldOf(failing("")) == "/targets");
  // What is not an InvalidInput passes through.
  CHECK(locatedAsPinMethod("tps", [] { return 7; }) == 7);
}

// Meshing a cut-out again with other parameters: a new shape from the same
// picture, with the pins whose points are still inside carried over.
#include <catch2/catch.hpp>

#include "http_test_support.h"
#include "tests/data_files.h"

using namespace deform;
using namespace deform::test;

namespace {

/// The puffin cut out with the default parameters, and its id.
std::string puffin(ApiClient& client) {
  const Reply reply = client.sendRaw("POST", "/v1/shapes?name=puffin&density=coarse",
                                     dataFile("puffin.png"), "image/png", {});
  REQUIRE(reply.status == 201);
  return reply.json()["id"].get<std::string>();
}

Reply remesh(ApiClient& client, const std::string& id, const std::string& query) {
  return client.sendRaw("POST", shapePath(id, "/remesh") + query, "", "", {});
}

}  // namespace

TEST_CASE("A cut-out meshed again keeps its picture and the pins still inside", "[http][cutout]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = puffin(client);
  const Json before = client.get(shapePath(id)).json();
  // The top of the head and a foot.
  const Json pins = {{"pins", {{{"point", {48, 30}}}, {{"point", {72, 180}}}}}};
  REQUIRE(client.put(shapePath(id, "/pins"), pins).status == 200);

  const Reply finer = remesh(client, id, "?density=fine");
  REQUIRE(finer.status == 201);
  const Json body = finer.json();
  const std::string next = body["id"].get<std::string>();
  CHECK(next != id);
  CHECK(finer.header("Location") == "/v1/shapes/" + next);
  CHECK(body["source"] == id);
  CHECK(body["name"] == "puffin");
  CHECK(body["image"] == before["image"]);
  CHECK(body["cutout"]["max_area"].get<double>() < 64);
  CHECK(body["vertex_count"].get<int>() > before["mesh"]["vertices"].size());
  CHECK(body["kept_pins"] == Json::array({0, 1}));
  CHECK(body["dropped_pins"] == Json::array());
  // The pins hold the same points on the new mesh, and the new shape deforms.
  const Json shape = client.get(shapePath(next)).json();
  REQUIRE(shape["pins"].size() == 2);
  CHECK(shape["pins"] == body["pins"]);
  for (int p = 0; p < 2; ++p)
    CHECK(maxDifference(matrixOf(Json::array({shape["pins"][p]["rest"]})),
                        matrixOf(Json::array({pins["pins"][p]["point"]}))) < 1e-9);
  CHECK(client.post(shapePath(next, "/deform"), deformBody(matrixOf(Json::array({{40, 40}, {72, 180}})))).status == 200);
  CHECK(client.get(shapePath(next, "/image")).status == 200);
  // The old shape is as it was.
  CHECK(client.get(shapePath(id)).json()["mesh"] == before["mesh"]);

  // A pin on the outline (vertex 0 of a cut-out lies on it, 2 px out from the
  // alpha edge) is outside a tighter outline, and is dropped.
  const Json margin = before["mesh"]["vertices"][0];
  const Json twoPins = {{"pins", {{{"point", {48, 30}}}, {{"point", margin}}}}};
  REQUIRE(client.put(shapePath(id, "/pins"), twoPins).status == 200);
  const Reply tight = remesh(client, id, "?expand=0&alpha_threshold=0.99");
  REQUIRE(tight.status == 201);
  CHECK(tight.json()["kept_pins"] == Json::array({0}));
  CHECK(tight.json()["dropped_pins"] == Json::array({1}));
  CHECK(tight.json()["pins"].size() == 1);
}

TEST_CASE("Meshing again is refused for a mesh, an unknown id and bad parameters", "[http][cutout][errors]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string mesh = createShape(client, bar());
  expectError(remesh(client, mesh, ""), 404, "not_found", "<none>");
  expectError(remesh(client, std::string(32, 'a'), ""), 404, "not_found", "<none>");
  const std::string id = puffin(client);
  expectError(remesh(client, id, "?expand=100"), 400, "invalid_field", "/expand");
  expectError(remesh(client, id, "?density=huge"), 400, "invalid_field", "/density");
  expectError(remesh(client, id, "?alpha_threshold=2"), 400, "invalid_field", "/alpha_threshold");
  CHECK(remesh(client, id, "").status == 201);
}

// Shapes over real HTTP: create (mesh, OBJ, OFF), get, list, delete, pins,
// and the service documents.
#include <algorithm>
#include <catch2/catch.hpp>
#include <fstream>

#include "core/mesh/shapes.h"
#include "http_test_support.h"
#include "proto/documents.h"

using namespace deform;
using namespace deform::test;

namespace {

const char* const kSquareObj =
    "# unit square as two triangles\n"
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "f 1 2 3\nf 1 3 4\n";

const char* const kSquareOff =
    "OFF\n"
    "4 2 0\n"
    "0 0\n1 0\n1 1\n0 1\n"
    "3 0 1 2\n3 0 2 3\n";

}  // namespace

TEST_CASE("Health reports ok, the session count and the version", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  const Reply reply = client.get("/healthz");
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  CHECK(body["status"] == "ok");
  CHECK(body["sessions"] == 0);
  CHECK(body["version"] == "0.1.0");
}

TEST_CASE("The OpenAPI document and every schema are served as JSON", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  const Reply openapi = client.get("/v1/openapi.json");
  REQUIRE(openapi.status == 200);
  CHECK(openapi.header("Content-Type") == "application/json");
  CHECK(openapi.json().contains("openapi"));

  for (const char* name : {"error", "mesh", "vertices", "health", "create_shape_request",
                           "create_shape_response", "shape", "shape_list", "pins_request",
                           "pins_response", "deform_request", "deform_response"}) {
    INFO(name);
    const Reply schema = client.get(std::string("/v1/schemas/") + name + ".json");
    REQUIRE(schema.status == 200);
    CHECK(schema.json().is_object());
  }
  CHECK(client.get("/v1/schemas/nonexistent.json").status == 404);
}

TEST_CASE("A shape created from a JSON mesh reads back with its mesh, pose and pins", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();
  const Reply created = client.post("/v1/shapes", meshBody(mesh, "my bar"));
  REQUIRE(created.status == 201);
  const Json summary = created.json();
  const std::string id = summary["id"];
  CHECK(id.size() == 32);
  CHECK(created.header("Location") == shapePath(id));
  CHECK(summary["name"] == "my bar");
  CHECK(summary["vertex_count"] == mesh.vertexCount());
  CHECK(summary["triangle_count"] == mesh.triangleCount());
  CHECK(summary["components"] == 1);
  CHECK(summary["flipped_components"].empty());
  CHECK(summary["unreferenced_vertices"].empty());

  const Reply shape = client.get(shapePath(id));
  REQUIRE(shape.status == 200);
  const Json body = shape.json();
  CHECK(body["id"] == id);
  CHECK(maxDifference(matrixOf(body["mesh"]["vertices"]), mesh.vertices) == 0);
  CHECK(body["mesh"]["triangles"].size() == static_cast<std::size_t>(mesh.triangleCount()));
  CHECK(maxDifference(matrixOf(body["pose"]), mesh.vertices) == 0);
  CHECK(body["pins"].empty());
}

TEST_CASE("Shapes are created from OBJ and OFF text", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  for (const auto& [key, text] : {std::pair{"obj", kSquareObj}, std::pair{"off", kSquareOff}}) {
    INFO(key);
    const Reply created = client.post("/v1/shapes", Json{{key, text}, {"name", key}});
    REQUIRE(created.status == 201);
    const Json summary = created.json();
    CHECK(summary["vertex_count"] == 4);
    CHECK(summary["triangle_count"] == 2);
    const Reply shape = client.get(shapePath(summary["id"]));
    REQUIRE(shape.status == 200);
    CHECK(shape.json()["mesh"]["vertices"][2] == Json::array({1.0, 1.0}));
  }
}

TEST_CASE("A clockwise mesh is flipped and unreferenced vertices are reported", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  Mesh2 mesh;
  mesh.vertices.resize(5, 2);
  mesh.vertices << 0, 0, 1, 0, 1, 1, 0, 1, 5, 5;
  mesh.triangles.resize(2, 3);
  mesh.triangles << 0, 2, 1, 0, 3, 2;  // clockwise
  const Reply created = client.post("/v1/shapes", meshBody(mesh));
  REQUIRE(created.status == 201);
  CHECK(created.json()["flipped_components"] == Json::array({0}));
  CHECK(created.json()["unreferenced_vertices"] == Json::array({4}));
}

TEST_CASE("Shapes are listed in id order, a page at a time, and deleted", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  std::vector<std::string> ids;
  for (const char* name : {"a", "b", "c", "d", "e"}) ids.push_back(createShape(client, bar(), name));
  std::sort(ids.begin(), ids.end());

  Json list = client.get("/v1/shapes").json();
  REQUIRE(list["shapes"].size() == 5);
  CHECK_FALSE(list.contains("next"));
  for (std::size_t i = 0; i < ids.size(); ++i) CHECK(list["shapes"][i]["id"] == ids[i]);
  CHECK(list["shapes"][0]["vertex_count"] == bar().vertexCount());
  CHECK(list["shapes"][0]["triangle_count"] == bar().triangleCount());
  CHECK(list["shapes"][0]["components"] == 1);

  // Pages of two: every shape exactly once, in order, then no "next".
  std::vector<std::string> paged;
  std::string after;
  for (int page = 0; page < 5; ++page) {
    const Json body =
        client.get("/v1/shapes?limit=2" + (after.empty() ? "" : "&after=" + after)).json();
    CHECK(body["shapes"].size() <= 2);
    for (const Json& shape : body["shapes"]) paged.push_back(shape["id"].get<std::string>());
    if (!body.contains("next")) break;
    after = body["next"].get<std::string>();
    CHECK(after == paged.back());
  }
  CHECK(paged == ids);

  for (const char* query : {"limit=0", "limit=1001", "limit=x", "limit=2.5"}) {
    const Reply bad = client.get(std::string("/v1/shapes?") + query);
    CHECK(bad.status == 400);
    CHECK(bad.json()["error"]["field"] == "/limit");
  }
  const Reply badAfter = client.get("/v1/shapes?after=../etc");
  CHECK(badAfter.status == 400);
  CHECK(badAfter.json()["error"]["field"] == "/after");

  const std::string a = ids[0];
  const Reply deleted = client.del(shapePath(a));
  CHECK(deleted.status == 204);
  CHECK(deleted.body.empty());
  CHECK(client.get(shapePath(a)).status == 404);
  CHECK(client.del(shapePath(a)).status == 404);
  list = client.get("/v1/shapes").json();
  REQUIRE(list["shapes"].size() == 4);
  CHECK(list["shapes"][0]["id"] == ids[1]);
  CHECK(client.get("/healthz").json()["sessions"] == 4);
}

TEST_CASE("Pins are set by vertex and by point and read back resolved", "[http]") {
  TestServer server;
  ApiClient client(server.port());
  const Mesh2 mesh = bar();  // 17×5 vertices over [0,4]×[0,1], spacing 0.25
  const std::string id = createShape(client, mesh);

  const Json request = {{"pins", {{{"vertex", 0}}, {{"point", {3.9, 0.95}}}}}};
  const Reply reply = client.put(shapePath(id, "/pins"), request);
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  REQUIRE(body["pins"].size() == 2);
  CHECK(body["pins"][0]["vertex"] == 0);
  CHECK(body["pins"][0]["rest"] == Json::array({0.0, 0.0}));
  // A point is held where it is: by the corners of the triangle that holds it.
  CHECK_FALSE(body["pins"][1].contains("vertex"));
  const int t = body["pins"][1]["triangle"].get<int>();
  Eigen::Vector2d held = Eigen::Vector2d::Zero();
  for (int k = 0; k < 3; ++k)
    held += body["pins"][1]["barycentric"][k].get<double>() * mesh.vertices.row(mesh.triangles(t, k)).transpose();
  CHECK((held - Eigen::Vector2d(3.9, 0.95)).norm() < 1e-12);
  CHECK(std::abs(body["pins"][1]["rest"][0].get<double>() - 3.9) < 1e-12);
  CHECK(std::abs(body["pins"][1]["rest"][1].get<double>() - 0.95) < 1e-12);
  // Only the vertex pin leaves the free vertices.
  CHECK(body["solver"]["free_vertices"] == mesh.vertexCount() - 1);
  CHECK(body["solver"]["precompute_ms"].get<double>() >= 0);
  CHECK_FALSE(body["solver"]["backend"].get<std::string>().empty());
  CHECK(body["solver"]["coarse_levels"] == 0);  // too few vertices for a multi-level start

  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["pins"] == body["pins"]);

  SECTION("an empty list clears them") {
    const Reply cleared = client.put(shapePath(id, "/pins"), pinsBody({}));
    REQUIRE(cleared.status == 200);
    CHECK(cleared.json()["pins"].empty());
    CHECK(client.get(shapePath(id)).json()["pins"].empty());
  }
}

TEST_CASE("The web page is served at / and nothing outside its folder is", "[http]") {
  TempDir dir;
  const auto site = dir.path() / "site";
  std::filesystem::create_directories(site);
  std::ofstream(site / "index.html") << "<p>hello</p>";
  std::ofstream(dir.path() / "secret.txt") << "secret";
  std::filesystem::create_symlink(dir.path() / "secret.txt", site / "link.txt");

  TestServerOptions options;
  options.webDir = site;
  TestServer server(options);
  ApiClient client(server.port());

  const Reply page = client.get("/");
  REQUIRE(page.status == 200);
  CHECK(page.header("Content-Type").rfind("text/html", 0) == 0);
  CHECK(page.body == "<p>hello</p>");
  CHECK(client.get("/index.html").body == "<p>hello</p>");

  for (const char* path : {"/../secret.txt", "/%2e%2e/secret.txt", "/link.txt", "/missing.html",
                           "//etc/passwd", "/./index.html"}) {
    INFO(path);
    const Reply refused = client.get(path);
    CHECK(refused.status == 404);
    CHECK(refused.errorCode() == "not_found");
  }
}

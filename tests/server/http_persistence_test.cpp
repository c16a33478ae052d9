// The embedded store over real HTTP: a restarted server finds its sessions.
#include <catch2/catch.hpp>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

TEST_CASE("A server restarted on the same data dir has the shape, pins and pose back",
          "[http][persistence]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  const Eigen::MatrixX2d targets = barSwingTargets();

  std::string id;
  Json before;
  int coldIterations = 0;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = createShape(client, bar(), "kept");
    setPins(client, id, barEndPins());
    const Json result =
        client.post(shapePath(id, "/deform"), deformBody(targets, 200, 1e-6)).json();
    coldIterations = result["iterations"];
    before = client.get(shapePath(id)).json();
  }  // stopping writes the pose that the flusher has not written yet

  TestServer server(options);
  ApiClient client(server.port());
  const Reply after = client.get(shapePath(id));
  REQUIRE(after.status == 200);
  const Json body = after.json();
  CHECK(body["name"] == "kept");
  CHECK(body["mesh"] == before["mesh"]);
  CHECK(body["pins"] == before["pins"]);
  CHECK(body["pose"] == before["pose"]);  // exactly: numbers round-trip

  // The deformer is rebuilt on demand, and the stored pose is still the warm start.
  const Json again = client.post(shapePath(id, "/deform"), deformBody(targets, 200, 1e-6)).json();
  CHECK(again["iterations"].get<int>() < coldIterations);
}

TEST_CASE("Deleting a shape removes it from the store for good", "[http][persistence]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  std::string kept, removed;
  {
    TestServer server(options);
    ApiClient client(server.port());
    kept = createShape(client, bar(), "kept");
    removed = createShape(client, bar(), "removed");
    CHECK(std::filesystem::exists(data.path() / "shapes" / (removed + ".json")));
    REQUIRE(client.del(shapePath(removed)).status == 204);
    CHECK_FALSE(std::filesystem::exists(data.path() / "shapes" / (removed + ".json")));
  }
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(client.get(shapePath(kept)).status == 200);
  CHECK(client.get(shapePath(removed)).status == 404);
}

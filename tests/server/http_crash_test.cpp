// The real deform-server binary killed with SIGKILL: what was answered is
// served again after a restart.
#include <signal.h>

#include <catch2/catch.hpp>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

TEST_CASE("After kill -9 a restarted server serves every answered change again",
          "[http][persistence][crash]") {
  TempDir data;
  const int port = freePort();
  const Mesh2 mesh = bar();
  std::string id;
  {
    ServerProcess server(data.path(), port);
    ApiClient client(port);
    id = createShape(client, mesh);
    setPins(client, id, barEndPins());
    REQUIRE(client.post(shapePath(id, "/poses"), {{"name", "kept"}}).status == 201);
    server.kill(SIGKILL);  // no flush, no destructor
  }
  ServerProcess server(data.path(), port);
  ApiClient client(port);
  const Reply shape = client.get(shapePath(id));
  REQUIRE(shape.status == 200);
  CHECK(shape.json().at("pins").size() == barEndPins().size());
  CHECK(client.get(shapePath(id, "/poses/kept")).status == 200);
  // And it deforms with them (the factorization rebuilt on first use).
  const Reply deformed = client.post(shapePath(id, "/deform"), deformBody(barSwingTargets(), 5, 0));
  CHECK(deformed.status == 200);
}

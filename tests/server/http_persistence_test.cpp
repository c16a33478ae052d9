// The embedded store over real HTTP: a restarted server finds its sessions.
#include <catch2/catch.hpp>
#include <fstream>

#include "http_test_support.h"
#include "server/session_file.h"

using namespace deform;
using namespace deform::test;

namespace {

/// The directory of a stored session (server/store/file_medium.h).
std::filesystem::path sessionDir(const TempDir& data, const std::string& id) {
  return data.path() / "shapes" / id;
}

/// The stored session's manifest.
Json manifestOf(const TempDir& data, const std::string& id) {
  return Json::parse(server::readFile(sessionDir(data, id) / "session.json"));
}

/// The file of the weights the manifest names.
std::filesystem::path weightsFileOf(const TempDir& data, const std::string& id) {
  return sessionDir(data, id) / manifestOf(data, id).at("weights").at("file").get<std::string>();
}

}  // namespace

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
    CHECK(std::filesystem::exists(sessionDir(data, removed) / "session.json"));
    REQUIRE(client.del(shapePath(removed)).status == 204);
    CHECK_FALSE(std::filesystem::exists(sessionDir(data, removed)));
    CHECK(std::filesystem::exists(sessionDir(data, kept) / "session.json"));
  }
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(client.get(shapePath(kept)).status == 200);
  CHECK(client.get(shapePath(removed)).status == 404);
}

TEST_CASE("Handles and weights come back after a restart without being recomputed",
          "[http][persistence][skinning]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  options.backgroundWeightsWork = 0;  // any computation would show as a job
  const Json handles = {{"handles",
                         {{{"type", "bone"}, {"from", {0.25, 0.5}}, {"to", {1.5, 0.5}}},
                          {{"type", "point"}, {"vertex", 50}}}}};
  const Headers binary = {{"Accept", "application/octet-stream"}};

  std::string id;
  Json result;
  std::string weights;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = createShape(client, bar(), "skinned");
    result = setHandles(client, id, handles);
    weights = client.get(shapePath(id, "/weights"), binary).body;
    REQUIRE(server.app().jobs().submitted() == 1);
  }
  const Json stored = manifestOf(data, id);
  const std::filesystem::path weightsFile = weightsFileOf(data, id);
  REQUIRE(std::filesystem::exists(weightsFile));
  const auto written = std::filesystem::last_write_time(weightsFile);

  {
    TestServer server(options);
    ApiClient client(server.port());
    const Json shape = client.get(shapePath(id)).json();
    CHECK(shape["handles"] == result["handles"]);
    CHECK(shape["weights"] == result["weights"]);
    CHECK(client.get(shapePath(id, "/weights"), binary).body == weights);  // bit for bit
    // The same handle set again: the stored result, no job.
    const Reply again = client.put(shapePath(id, "/handles"), handles);
    REQUIRE(again.status == 200);
    CHECK(again.json() == result);
    const Json transforms = {{{"from", {0.25, 0.5}}, {"to", {1.5, 0.5}}}, {{"target", {4, 0.5}}}};
    const Reply deformed = client.post(shapePath(id, "/deform"), lbsBody(transforms));
    REQUIRE(deformed.status == 200);
    CHECK(maxDifference(matrixOf(deformed.json()["vertices"]), bar().vertices) <= 1e-9);
    CHECK(server.app().jobs().submitted() == 0);
  }
  // Deforms rewrite the manifest and the pose, not the weights.
  const Json after = manifestOf(data, id);
  CHECK(after.at("revision").get<std::uint64_t>() > stored.at("revision").get<std::uint64_t>());
  CHECK(after.at("pose") != stored.value("pose", Json()));
  CHECK(after.at("weights") == stored.at("weights"));
  CHECK(std::filesystem::last_write_time(weightsFile) == written);

  // Deleting the shape removes its weights too.
  TestServer server(options);
  ApiClient client(server.port());
  REQUIRE(client.del(shapePath(id)).status == 204);
  CHECK_FALSE(std::filesystem::exists(weightsFile));
  CHECK_FALSE(std::filesystem::exists(sessionDir(data, id)));
}

TEST_CASE("Weights that do not match their checksum are recomputed when the shape is read",
          "[http][persistence][skinning]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  std::string id;
  Json result;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = createShape(client, bar(), "skinned");
    result = setHandles(client, id, pointHandlesBody({34, 50}));
  }
  const std::filesystem::path weightsFile = weightsFileOf(data, id);
  {
    // Same size, other bytes: only the checksum can tell.
    std::string bytes = server::readFile(weightsFile);
    bytes[bytes.size() - 1] ^= 1;
    std::ofstream(weightsFile, std::ios::binary | std::ios::trunc) << bytes;
  }
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(server.app().jobs().submitted() == 0);  // nothing is read at start-up
  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["handles"] == result["handles"]);
  // The first use of the weights starts their job.
  Reply weights = client.get(shapePath(id, "/weights"));
  if (weights.status == 409) {
    // Still computing, or done by the time the shape is read again.
    const Json pending = client.get(shapePath(id)).json();
    if (pending.contains("weights_job"))
      CHECK(waitForJob(client, pending["weights_job"].get<std::string>())["status"] == "done");
    else
      REQUIRE(pending.contains("weights"));
    weights = client.get(shapePath(id, "/weights"));
  }
  REQUIRE(weights.status == 200);
  CHECK(weights.json()["weights"][34] == Json::array({1.0, 0.0}));
  CHECK(server.app().jobs().submitted() == 1);
}

TEST_CASE("Pin sets and stored poses are on disk before they are answered", "[http][persistence]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  options.flushInterval = std::chrono::hours(1);  // the flusher never runs in this test
  TestServer server(options);
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const auto stored = [&] { return manifestOf(data, id); };

  setPins(client, id, barEndPins());
  CHECK(stored().at("pins").get<std::vector<int>>() == barEndPins());
  REQUIRE(client.post(shapePath(id, "/poses"), {{"name", "kept"}}).status == 201);
  CHECK(stored().at("poses").contains("kept"));
  REQUIRE(client.del(shapePath(id, "/poses/kept")).status == 204);
  CHECK(stored().at("poses").empty());
  // A deform is written back later, off the drag path.
  const Json before = stored();
  REQUIRE(client.post(shapePath(id, "/deform"), deformBody(barSwingTargets(), 5, 0)).status == 200);
  CHECK(stored().value("pose", Json()) == before.value("pose", Json()));
  CHECK(stored().at("revision") == before.at("revision"));
}

// Two servers on one store: a handle set's weights are computed by one of
// them, and reach the other through the store.
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <random>
#include <thread>

#include "core/mesh/shapes.h"
#include "proto/codec.h"
#include "server/app.h"

#include "app_test_support.h"

using namespace deform;
using namespace deform::server;
using deform::test::call;
using deform::test::json;
using proto::Json;

namespace {

struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-replica-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
};

/// Polls `done` every 20 ms for up to two minutes.
template <typename Done>
bool eventually(Done done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

}  // namespace

TEST_CASE("Of two servers asked for one handle set's weights, one computes them and the other "
          "gets them through the store",
          "[store][jobs]") {
  DataDir dir;
  AppOptions options;
  options.dataDir = dir.path;
  options.createSample = false;
  options.flushInterval = std::chrono::milliseconds(50);
  options.backgroundWeightsWork = 0;  // every handle set is a job
  App first(options), second(options);

  // 9,850 vertices (197×50) × 8 handles: a job of a second or more on two cores.
  const Mesh2 mesh = makeBar(50);
  const Response created =
      call(first, "POST", "/v1/shapes",
           proto::dumpJson({{"mesh", proto::meshJson(mesh)}, {"name", "shared"}}));
  REQUIRE(created.status == 201);
  const std::string shape = "/v1/shapes/" + json(created)["id"].get<std::string>();
  Json handles = Json::array();
  for (const int column : {0, 28, 56, 84, 112, 140, 168, 196})
    handles.push_back({{"type", "point"}, {"vertex", 25 * 197 + column}});
  const Response put = call(first, "PUT", shape + "/handles", proto::dumpJson({{"handles", handles}}));
  REQUIRE(put.status == 202);
  const std::string job = json(put)["job"].get<std::string>();

  // The second server reads the session (handles stored, weights not yet)
  // while the first computes: it answers pending, and its own job waits for
  // the lease of the one that took it first instead of computing too.
  const Response pending = call(second, "GET", shape + "/weights");
  const Json running = json(call(first, "GET", "/v1/jobs/" + job));
  if (running["status"] == "done")
    WARN("the first server finished before the second asked: nothing was shared");
  else
    CHECK(pending.status == 409);

  REQUIRE(eventually([&] { return json(call(first, "GET", "/v1/jobs/" + job))["status"] == "done"; }));
  Response weights;
  REQUIRE(eventually([&] {
    weights = call(second, "GET", shape + "/weights");
    return weights.status == 200;
  }));
  const Response firstWeights = call(first, "GET", shape + "/weights");
  REQUIRE(firstWeights.status == 200);
  CHECK(weights.body == firstWeights.body);
  // The same computation: its report, wall time included, came from the first.
  const Json report = json(call(second, "GET", shape))["weights"];
  CHECK(report == json(call(first, "GET", shape))["weights"]);
  CHECK(report["milliseconds"].get<double>() > 0);
}

// Concurrency over real HTTP: sessions deform in parallel without disturbing
// each other, and a deform never sees half of a pin update.
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

/// Targets of step k of a drag: the right end rotated a little more each time.
Eigen::MatrixX2d dragTargets(int ny, int step) {
  const Mesh2 mesh = bar(ny);
  const std::vector<int> pins = barEndPins(ny);
  Eigen::MatrixX2d targets = rowsOf(mesh.vertices, pins);
  targets.bottomRows(ny) = rigidMotion(targets.bottomRows(ny), 0.15 * (step + 1),
                                       Eigen::Vector2d(0, 0.5), Eigen::Vector2d::Zero());
  return targets;
}

}  // namespace

TEST_CASE("Deforms on two sessions run in parallel and match the same drag run alone",
          "[http][concurrency]") {
  constexpr int ny = 9, steps = 8;
  TestServer server;
  std::string ids[2];
  {
    ApiClient client(server.port());
    for (auto& id : ids) {
      id = createShape(client, bar(ny));
      setPins(client, id, barEndPins(ny));
    }
  }

  std::vector<Json> results[2];
  std::thread threads[2];
  for (int s = 0; s < 2; ++s)
    threads[s] = std::thread([&, s] {
      ApiClient client(server.port());
      for (int k = 0; k < steps; ++k) {
        const Reply reply =
            client.post(shapePath(ids[s], "/deform"), deformBody(dragTargets(ny, k), 10, 0));
        // Json::parse, not reply.json(): no Catch assertion off the test's thread.
        results[s].push_back(reply.status == 200 ? Json::parse(reply.body, nullptr, false)
                                                 : Json());
      }
    });
  for (auto& thread : threads) thread.join();

  // The same drag on two sessions from the same start gives the same poses.
  for (int k = 0; k < steps; ++k) {
    INFO("step " << k);
    REQUIRE(results[0][k].is_object());
    REQUIRE(results[1][k].is_object());
    const Eigen::MatrixX2d a = matrixOf(results[0][k]["vertices"]);
    const Eigen::MatrixX2d b = matrixOf(results[1][k]["vertices"]);
    CHECK(maxDifference(a, b) <= 1e-12);
    CHECK(maxDifference(rowsOf(a, barEndPins(ny)), dragTargets(ny, k)) == 0);
  }
}

TEST_CASE("A deform racing a pin update sees the old pins or the new ones, never a mix",
          "[http][concurrency]") {
  TestServer server;
  const Mesh2 mesh = bar();
  const std::vector<int> twoPins = {0, 16};
  const std::vector<int> threePins = {0, 16, 84};
  std::string id;
  {
    ApiClient client(server.port());
    id = createShape(client, mesh);
    setPins(client, id, twoPins);
  }
  const auto targetsFor = [&](const std::vector<int>& pins) {
    return rigidMotion(rowsOf(mesh.vertices, pins), 0.3, Eigen::Vector2d(2, 0.5),
                       Eigen::Vector2d(0.5, 0));
  };

  std::atomic<bool> done{false};
  std::atomic<int> failures{0};
  std::thread pinner([&] {
    ApiClient client(server.port());
    for (int k = 0; k < 20; ++k) {
      const Reply reply = client.put(shapePath(id, "/pins"), pinsBody(k % 2 ? twoPins : threePins));
      if (reply.status != 200) ++failures;
    }
    done = true;
  });

  int matched = 0, mismatched = 0;
  {
    ApiClient client(server.port());
    for (int k = 0; !done || k < 10; ++k) {
      const std::vector<int>& pins = k % 2 ? twoPins : threePins;
      const Reply reply = client.post(shapePath(id, "/deform"), deformBody(targetsFor(pins), 5, 0));
      if (reply.status == 200) {
        // Solved with exactly the pins the targets were meant for.
        ++matched;
        const Eigen::MatrixX2d vertices = matrixOf(reply.json()["vertices"]);
        CHECK(maxDifference(rowsOf(vertices, pins), targetsFor(pins)) == 0);
      } else {
        // The other pin set was current: its count does not match the targets.
        ++mismatched;
        CHECK(reply.status == 422);
        CHECK(reply.errorField() == "/targets");
      }
    }
  }
  pinner.join();
  CHECK(failures == 0);
  CHECK(matched + mismatched >= 10);

  ApiClient client(server.port());
  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["pins"].size() == twoPins.size());  // the last update (k = 19) set two pins
}

namespace {

/// Holds every request carrying `X-Test-Hold` on its worker until release().
/// The server cannot stop while a request is held: a ReleaseOnExit declared
/// after the server and the held requests' futures releases it first.
class WorkerHold {
 public:
  WorkerHold() : released_(promise_.get_future().share()) {}
  ~WorkerHold() { release(); }
  /// For TestServerOptions::beforeHandling.
  std::function<void(const server::Request&)> hook() const {
    return [released = released_](const server::Request& request) {
      if (!request.header("X-Test-Hold").empty()) released.wait();
    };
  }
  void release() {
    if (!done_) promise_.set_value();
    done_ = true;
  }

 private:
  std::promise<void> promise_;
  std::shared_future<void> released_;
  bool done_ = false;
};

struct ReleaseOnExit {
  WorkerHold& hold;
  ~ReleaseOnExit() { hold.release(); }
};

/// Sends a held request from its own thread (GET /v1/shapes).
std::future<Reply> heldRequest(int port) {
  return std::async(std::launch::async, [port] {
    return ApiClient(port).get("/v1/shapes", {{"X-Test-Hold", "1"}});
  });
}

/// Waits until the server's queue holds `depth` requests.
bool queueReaches(server::HttpQueueStats const& stats, std::size_t depth) {
  for (int i = 0; i < 500; ++i) {
    if (stats.queued >= depth) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

}  // namespace

TEST_CASE("Past the bounded queue requests get 503 with Retry-After; probes still answer",
          "[http][concurrency][overload]") {
  WorkerHold hold;
  TestServerOptions options;
  options.threads = 1;
  options.maxQueued = 1;
  options.beforeHandling = hold.hook();
  TestServer server(options);
  const server::HttpQueueStats& stats = server.queueStats();

  std::future<Reply> busy, waiting;
  const ReleaseOnExit releaseFirst{hold};
  busy = heldRequest(server.port());  // holds the one worker
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  waiting = heldRequest(server.port());  // fills the queue
  REQUIRE(queueReaches(stats, 1));

  ApiClient client(server.port());
  const auto start = std::chrono::steady_clock::now();
  const Reply refused =
      client.sendRaw("POST", "/v1/shapes", meshBody(bar()).dump(), "application/json");
  CHECK(refused.status == 503);
  CHECK(refused.errorCode() == "overloaded");
  CHECK(refused.header("Retry-After") == "1");
  CHECK(refused.header("Connection") == "close");
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  // Nothing was created.
  CHECK(server.app().store().size() == 0);
  CHECK(ApiClient(server.port()).get("/healthz").status == 200);
  const Reply metrics = ApiClient(server.port()).get("/metrics");
  CHECK(metrics.body.find("deform_http_rejected_total 1\n") != std::string::npos);
  CHECK(metrics.body.find("deform_http_queue_depth 1\n") != std::string::npos);
  CHECK(stats.rejected == 1);
  hold.release();
  CHECK(busy.get().status == 200);
  CHECK(waiting.get().status == 200);
}

TEST_CASE("A request that waited too long for a worker gets 503", "[http][concurrency][overload]") {
  WorkerHold hold;
  TestServerOptions options;
  options.threads = 1;
  options.maxQueueWait = std::chrono::milliseconds(300);
  options.beforeHandling = hold.hook();
  TestServer server(options);

  std::future<Reply> busy, late;
  const ReleaseOnExit releaseFirst{hold};
  busy = heldRequest(server.port());
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  late = std::async(std::launch::async, [&] { return ApiClient(server.port()).get("/v1/shapes"); });
  REQUIRE(queueReaches(server.queueStats(), 1));
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  hold.release();  // the worker is free again: the waiting request is turned away
  CHECK(busy.get().status == 200);
  const Reply reply = late.get();
  CHECK(reply.status == 503);
  CHECK(reply.errorCode() == "overloaded");
  CHECK(reply.json().at("error").at("message").get<std::string>().find("waited too long") !=
        std::string::npos);
  // And the next one is served.
  CHECK(ApiClient(server.port()).get("/v1/shapes").status == 200);
}

TEST_CASE("Requests one after another are served by the worker that went idle last",
          "[http][concurrency]") {
  // A drag's requests then stay on one warm thread (and its OpenMP team)
  // instead of going round every worker in turn.
  std::mutex mutex;
  std::vector<std::thread::id> served;
  TestServerOptions options;
  options.threads = 8;
  options.beforeHandling = [&](const server::Request& request) {
    if (request.path != "/v1/shapes") return;
    std::lock_guard lock(mutex);
    served.push_back(std::this_thread::get_id());
  };
  TestServer server(options);
  ApiClient client(server.port());
  for (int k = 0; k < 24; ++k) {
    REQUIRE(client.get("/v1/shapes").status == 200);
    // A reply reaches the client before its worker is idle again; the pause
    // lets it get there first, as a user's next drag event does.
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  // Taken in turn, every request would go to another worker (23 changes).
  // A worker that is still finishing when the next request comes (on a
  // loaded machine) hands that one to the worker that went idle before it,
  // which then keeps the following ones: a change or two each time.
  std::lock_guard lock(mutex);
  REQUIRE(served.size() == 24);
  int changes = 0;
  for (size_t k = 1; k < served.size(); ++k) changes += served[k] != served[k - 1];
  CHECK(changes <= 6);
}

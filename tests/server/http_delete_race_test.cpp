// The real deform-server binary: a shape deleted while other requests change
// it stays deleted, in memory, on disk and after a restart.
#include <signal.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <thread>

#include "core/mesh/shapes.h"
#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

TEST_CASE("A shape deleted while pins are put and poses read stays deleted, also after a restart",
          "[http][persistence][delete]") {
  // Rounds of: two threads putting pins in a loop and two reading poses,
  // the shape deleted after 0.3 s, the threads going on for 0.5 s more.
  // Before tombstones the shape came back in most rounds.
  constexpr int kRounds = 6;
  TempDir data;
  const int port = freePort();
  const Mesh2 grid = makeGrid(80, 80, 0, 0, 79, 79);
  std::vector<std::string> deleted;
  std::atomic<int> serverErrors{0};
  {
    ServerProcess server(data.path(), port);
    for (int round = 0; round < kRounds; ++round) {
      ApiClient client(port);
      const std::string id = createShape(client, grid, "grid");
      std::atomic<bool> stop{false};
      std::vector<std::thread> threads;
      for (int t = 0; t < 2; ++t)
        threads.emplace_back([&, t] {
          ApiClient own(port);
          for (int k = 1 + t; !stop; k = (k + 37) % grid.vertexCount()) {
            const Reply reply = own.put(shapePath(id, "/pins"), pinsBody({0, std::max(1, k)}));
            if (reply.status >= 500 || reply.status == 0) ++serverErrors;
          }
        });
      for (int t = 0; t < 2; ++t)
        threads.emplace_back([&] {
          ApiClient own(port);
          while (!stop) {
            const Reply reply = own.get(shapePath(id, "/poses"));
            if (reply.status >= 500 || reply.status == 0) ++serverErrors;
          }
        });
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      CHECK(client.del(shapePath(id)).status == 204);
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      stop = true;
      for (auto& thread : threads) thread.join();
      // Past the flusher's next write (once a second).
      std::this_thread::sleep_for(std::chrono::milliseconds(1200));
      CHECK(client.get(shapePath(id)).status == 404);
      CHECK_FALSE(std::filesystem::exists(data.path() / "shapes" / id));
      deleted.push_back(id);
    }
  }
  CHECK(serverErrors == 0);
  ServerProcess restarted(data.path(), port);
  ApiClient client(port);
  for (const std::string& id : deleted) CHECK(client.get(shapePath(id)).status == 404);
}

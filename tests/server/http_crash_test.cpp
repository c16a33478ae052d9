// The real deform-server binary killed with SIGKILL: what was answered is
// served again after a restart.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <thread>

#include "http_test_support.h"

extern char** environ;

using namespace deform;
using namespace deform::test;

namespace {

/// deform-server on a free loopback port over `dataDir`, as a child process.
class ServerProcess {
 public:
  ServerProcess(const std::filesystem::path& dataDir, int port) : port_(port) {
    const std::string portText = std::to_string(port);
    const std::string data = dataDir.string();
    std::vector<std::string> args = {
        DEFORM_SERVER_BINARY, "--host", "127.0.0.1", "--port", portText, "--data-dir", data};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    REQUIRE(posix_spawn(&pid_, DEFORM_SERVER_BINARY, &actions, nullptr, argv.data(), environ) == 0);
    posix_spawn_file_actions_destroy(&actions);
    // Ready when /healthz answers.
    for (int k = 0; k < 100; ++k) {
      ApiClient probe(port_);
      if (probe.get("/healthz").status == 200) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    FAIL("deform-server did not start");
  }
  ~ServerProcess() { kill(SIGTERM); }
  void kill(int signal) {
    if (pid_ <= 0) return;
    ::kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }

 private:
  int port_;
  pid_t pid_ = -1;
};

int freePort() {
  // The OS picks a port for a throwaway server; it is free again afterwards.
  TestServer probe;
  return probe.port();
}

}  // namespace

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

#pragma once
/// A real deform-server process for the benchmark programs.

#include <sys/types.h>

#include <filesystem>
#include <string>
#include <vector>

namespace deform::bench {

/// ../server/deform-server next to the running benchmark program (its build
/// tree's server), or "deform-server" when that cannot be told.
std::filesystem::path defaultServerPath();

/// A deform-server child process on a free loopback port with a scratch data
/// directory; stopped (SIGTERM, then SIGKILL) and cleaned up on destruction.
/// Its standard output and error go to a log file in the scratch directory.
class ServerProcess {
 public:
  /// Starts `executable` with `--port P --data-dir D` and then `extraArgs`,
  /// and waits until GET /healthz answers 200.
  /// @throws std::runtime_error if it cannot start or does not become healthy
  explicit ServerProcess(const std::filesystem::path& executable,
                         const std::vector<std::string>& extraArgs = {});
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  /// The child's process id; −1 once it has exited.
  pid_t pid() const { return pid_; }
  /// The server's output so far.
  std::string log() const;
  /// Whether the child has exited (it is then reaped).
  bool exited();

 private:
  void stop();
  bool waitForExit(int timeoutMs);

  std::filesystem::path dataDir_;
  int port_ = 0;
  pid_t pid_ = -1;
};

}  // namespace deform::bench

#include "bench/server_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "bench/bench_support.h"

// Last: cpp-httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen
// headers included after it.
#include <httplib.h>

extern char** environ;

namespace deform::bench {
namespace {

constexpr const char* kLoopback = "127.0.0.1";
constexpr int kStartupTimeoutMs = 20'000;
constexpr int kStopTimeoutMs = 10'000;
constexpr int kPollIntervalMs = 50;

/// A port that was free a moment ago: bound to port 0, read back, released.
int pickFreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof address;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) == 0;
  ::close(fd);
  if (!ok)
    throw std::runtime_error(std::string("cannot find a free port: ") + std::strerror(errno));
  return ntohs(address.sin_port);
}

std::filesystem::path makeScratchDir() {
  std::string pattern = (std::filesystem::temp_directory_path() / "deform-bench-XXXXXX").string();
  if (!::mkdtemp(pattern.data()))
    throw std::runtime_error(std::string("mkdtemp: ") + std::strerror(errno));
  return pattern;
}

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

std::filesystem::path defaultServerPath() {
  std::error_code error;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) return "deform-server";
  return (self.parent_path() / ".." / "server" / "deform-server").lexically_normal();
}

ServerProcess::ServerProcess(const std::filesystem::path& executable,
                             const std::vector<std::string>& extraArgs) {
  dataDir_ = makeScratchDir();
  port_ = pickFreePort();
  const std::string log = (dataDir_ / "server.log").string();
  std::vector<std::string> args = {executable.string(), "--port", std::to_string(port_),
                                   "--data-dir", (dataDir_ / "data").string()};
  args.insert(args.end(), extraArgs.begin(), extraArgs.end());
  std::vector<char*> argv;
  for (auto& arg : args) argv.push_back(arg.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  const int error = ::posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (error != 0) {
    pid_ = -1;
    std::filesystem::remove_all(dataDir_);
    throw std::runtime_error("cannot start " + executable.string() + ": " + std::strerror(error));
  }

  httplib::Client probe(kLoopback, port_);
  probe.set_connection_timeout(0, 200'000);
  const auto start = Clock::now();
  while (msSince(start) < kStartupTimeoutMs) {
    if (waitForExit(0)) {
      const std::string output = readFile(log);
      std::filesystem::remove_all(dataDir_);
      throw std::runtime_error(executable.string() + " exited at start:\n" + output);
    }
    const auto result = probe.Get("/healthz");
    if (result && result->status == 200) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(kPollIntervalMs));
  }
  stop();
  throw std::runtime_error(executable.string() + " did not answer GET /healthz on port " +
                           std::to_string(port_));
}

ServerProcess::~ServerProcess() { stop(); }

std::string ServerProcess::log() const { return readFile(dataDir_ / "server.log"); }

bool ServerProcess::exited() { return waitForExit(0); }

bool ServerProcess::waitForExit(int timeoutMs) {
  if (pid_ < 0) return true;
  const auto start = Clock::now();
  do {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return true;
    }
    if (timeoutMs > 0) std::this_thread::sleep_for(std::chrono::milliseconds(kPollIntervalMs));
  } while (msSince(start) < timeoutMs);
  return false;
}

void ServerProcess::stop() {
  if (pid_ >= 0) {
    ::kill(pid_, SIGTERM);
    if (!waitForExit(kStopTimeoutMs)) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }
  std::error_code ignored;
  std::filesystem::remove_all(dataDir_, ignored);
}

}  // namespace deform::bench

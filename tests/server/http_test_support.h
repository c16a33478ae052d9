#pragma once
/// Shared fixtures of the HTTP tests: a server on an ephemeral loopback port
/// and a client that records the traffic for the schema validator.

#include <sys/types.h>

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"
#include "server/app.h"
#include "server/http.h"

namespace deform::test {

using Json = nlohmann::json;
/// Request or response headers (names compared as given).
using Headers = std::multimap<std::string, std::string>;

/// A new directory under the system's temporary directory, removed with its
/// contents on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct TestServerOptions {
  /// Store root; empty: a temporary directory owned by the server.
  std::filesystem::path dataDir;
  /// Directory served at "/"; empty serves nothing.
  std::filesystem::path webDir;
  std::size_t maxBodyBytes = std::size_t{64} << 20;
  int threads = 4;
  /// AppOptions::backgroundWeightsWork: 0 sends every handle set to a job.
  std::int64_t backgroundWeightsWork = server::AppOptions{}.backgroundWeightsWork;
  /// ApiLimits::maxImagePixels.
  long long maxImagePixels = server::ApiLimits{}.maxImagePixels;
  /// ApiLimits::maxFrameVertices and maxDenseEntries.
  std::int64_t maxFrameVertices = server::ApiLimits{}.maxFrameVertices;
  std::int64_t maxDenseEntries = server::ApiLimits{}.maxDenseEntries;
  /// ApiLimits::maxWeightEntries.
  std::int64_t maxWeightEntries = server::ApiLimits{}.maxWeightEntries;
  /// ApiLimits::maxJobs.
  int maxJobs = server::ApiLimits{}.maxJobs;
  /// AppOptions::flushInterval (how often the store writes deforms back).
  std::chrono::milliseconds flushInterval{1000};
  /// AppOptions::apiKey and corsOrigins.
  std::string apiKey;
  std::vector<std::string> corsOrigins;
  /// AppOptions::listShapes.
  bool listShapes = true;
  /// HttpServerOptions::maxQueued and maxQueueWait.
  std::size_t maxQueued = server::HttpServerOptions{}.maxQueued;
  std::chrono::milliseconds maxQueueWait = server::HttpServerOptions{}.maxQueueWait;
  /// HttpServerOptions::headerTimeout, bodyTimeout, minBodyBytesPerSecond,
  /// maxHeaderBytes, maxHeaderFields and maxConnections.
  std::chrono::milliseconds headerTimeout = server::HttpServerOptions{}.headerTimeout;
  std::chrono::milliseconds bodyTimeout = server::HttpServerOptions{}.bodyTimeout;
  std::size_t minBodyBytesPerSecond = server::HttpServerOptions{}.minBodyBytesPerSecond;
  std::size_t maxHeaderBytes = server::HttpServerOptions{}.maxHeaderBytes;
  std::size_t maxHeaderFields = server::HttpServerOptions{}.maxHeaderFields;
  std::size_t maxConnections = server::HttpServerOptions{}.maxConnections;
  /// Called on the worker thread with each request before the App sees it
  /// (a test holds a worker busy with it); none by default.
  std::function<void(const server::Request&)> beforeHandling;
};

/// An App served on 127.0.0.1 at an ephemeral port. RAII: the destructor
/// stops the server and joins its thread, then closes the store (which
/// writes pending changes). Close clients before it goes.
class TestServer {
 public:
  explicit TestServer(TestServerOptions options = {});
  ~TestServer();
  int port() const { return http_->port(); }
  server::App& app() { return *app_; }
  const server::HttpQueueStats& queueStats() const { return http_->queueStats(); }

 private:
  std::optional<TempDir> ownDir_;
  std::unique_ptr<server::App> app_;
  /// The App's router behind TestServerOptions::beforeHandling, when given.
  server::Router hooked_;
  std::unique_ptr<server::HttpServer> http_;
};

/// What came back from one request.
struct Reply {
  /// 0 when the connection failed (the body then says why).
  int status = 0;
  std::string body;
  Headers headers;

  /// A response header's value ("" when absent); names are case-insensitive.
  std::string header(const std::string& name) const;
  /// The body as JSON (fails the test if it is not JSON; on the test's
  /// thread only).
  Json json() const;
  /// The error's field pointer ("<none>" when the error has none).
  std::string errorField() const;
  std::string errorCode() const;
};

/// An HTTP client for the API, usable from any thread (one client per
/// thread): it asserts nothing itself, since Catch's assertions may only be
/// used on the test's own thread. When DEFORM_RESPONSE_DUMP_DIR is set, every
/// JSON response is recorded there with the schema it must match (that of the
/// operation, or "error" for a 4xx/5xx), and so is every JSON request sent
/// through post()/put(), which callers use only for requests that are valid
/// against the operation's request schema.
class ApiClient {
 public:
  explicit ApiClient(int port);
  ~ApiClient();

  Reply get(const std::string& path, const Headers& headers = {});
  Reply del(const std::string& path);
  /// Sends a schema-valid JSON request (recorded).
  Reply post(const std::string& path, const Json& body, const Headers& headers = {});
  Reply put(const std::string& path, const Json& body);
  /// Sends any body with any Content-Type ("" for none); the request is not recorded.
  Reply sendRaw(const std::string& method, const std::string& path, const std::string& body,
                const std::string& contentType, const Headers& headers = {});

 private:
  // httplib stays in the .cpp: its <resolv.h> defines a `_res` macro that
  // breaks Eigen headers included after it.
  struct Connection;
  std::unique_ptr<Connection> connection_;
};

/// `{"mesh": {"vertices", "triangles"}, "name"}`.
Json meshBody(const Mesh2& mesh, const std::string& name = "test shape");
/// `{"pins": [{"vertex": i}, ...]}`.
Json pinsBody(const std::vector<int>& vertices);
/// `{"method": "arap", "targets", "iterations", "tolerance"}`.
Json deformBody(const Eigen::MatrixX2d& targets, int iterations = 10, double tolerance = 1e-6);

/// Creates a shape and returns its id (the test fails unless it gets 201).
std::string createShape(ApiClient& client, const Mesh2& mesh,
                        const std::string& name = "test shape");
/// Sets pins by vertex (the test fails unless it gets 200).
void setPins(ApiClient& client, const std::string& id, const std::vector<int>& vertices);

/// `[[x, y], ...]` → #V×2.
Eigen::MatrixX2d matrixOf(const Json& rows);
/// The given rows of V.
Eigen::MatrixX2d rowsOf(const Eigen::MatrixX2d& V, const std::vector<int>& rows);
/// V rotated by `angle` radians about `centre`, then translated by `shift`.
Eigen::MatrixX2d rigidMotion(const Eigen::MatrixX2d& V, double angle, const Eigen::Vector2d& centre,
                             const Eigen::Vector2d& shift);
/// Largest absolute entry of A − B.
double maxDifference(const Eigen::MatrixX2d& A, const Eigen::MatrixX2d& B);

/// The benchmark bar [0,4]×[0,1] with ny rows (ny = 5: 17×5 vertices).
Mesh2 bar(int ny = 5);
/// Left and right columns of bar(ny).
std::vector<int> barEndPins(int ny = 5);
/// Targets for barEndPins: the left end at rest, the right end swung 90°
/// counter-clockwise about (0, 0.5).
Eigen::MatrixX2d barSwingTargets(int ny = 5);

/// "/v1/shapes/<id>" + suffix.
std::string shapePath(const std::string& id, const std::string& suffix = "");

/// `{"handles": [{"type": "point", "vertex": i}, ...]}`.
Json pointHandlesBody(const std::vector<int>& vertices);
/// `{"method": "lbs", "transforms": transforms}`.
Json lbsBody(const Json& transforms);
/// `[[a, b, tx], [c, d, ty]]`.
Json matrixJson(const Eigen::Matrix<double, 2, 3>& A);

/// Polls GET /v1/jobs/<job> until it is no longer running (the test fails
/// after two minutes); returns its last state. Every progress seen is
/// appended to `progress` when given.
Json waitForJob(ApiClient& client, const std::string& job, std::vector<double>* progress = nullptr);
/// Sets handles and waits for their weights, whether the answer is 200 or
/// 202; returns the handles response (the test fails unless the weights
/// are computed).
Json setHandles(ApiClient& client, const std::string& id, const Json& body);

/// Checks that a reply is the error shape with this status, code and field
/// (a JSON pointer) and a non-empty message.
void expectError(const Reply& reply, int status, const std::string& code, const std::string& field);

/// deform-server, the real binary, as a child process on 127.0.0.1:`port`
/// over `dataDir`; the constructor returns once /healthz answers. The
/// destructor stops it with SIGTERM (if it still runs) and reaps it.
class ServerProcess {
 public:
  /// @param extraArgs  further flags ("--threads", "2")
  /// @param log        where the server's standard output (its log) goes
  ServerProcess(const std::filesystem::path& dataDir, int port,
                std::vector<std::string> extraArgs = {},
                const std::filesystem::path& log = "/dev/null");
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  /// Sends `signal` and waits for the process to end.
  void kill(int signal);
  /// Sends `signal` and returns at once.
  void signal(int signal);
  /// Waits up to `timeout` for the process to end; returns its waitpid
  /// status, or nothing if it still runs.
  std::optional<int> waitForExit(std::chrono::milliseconds timeout);

 private:
  int port_;
  pid_t pid_ = -1;
};

/// A loopback port that is free now (picked by the OS for a throwaway server).
int freePort();

/// Holds the app's (single) job worker busy until open() or destruction, so
/// that jobs submitted meanwhile stay queued. Declare it after the
/// TestServer: it must open before the server goes.
class JobGate {
 public:
  explicit JobGate(server::App& app);
  ~JobGate();
  void open();

 private:
  std::promise<void> promise_;
  std::shared_future<void> opened_;
  bool open_ = false;
};

}  // namespace deform::test

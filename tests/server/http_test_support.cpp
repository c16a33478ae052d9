#include "http_test_support.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <thread>

#include "core/mesh/shapes.h"

// Last: see ApiClient.
#include <httplib.h>

extern char** environ;

namespace deform::test {
namespace {

/// The schema a response must match, from its operation; "" for documents
/// and bodies that are not JSON messages of the API.
std::string responseSchema(const std::string& method, const std::string& path, int status) {
  // CORS preflights are answered for every path, outside the operations.
  if (method == "OPTIONS") return "";
  if (status >= 400) return "error";
  const bool shapes = path.rfind("/v1/shapes", 0) == 0;
  const auto ends = [&](const char* suffix) {
    const std::string s = suffix;
    return path.size() > s.size() && path.compare(path.size() - s.size(), s.size(), s) == 0;
  };
  if (method == "GET" && path == "/healthz") return "health";
  if (method == "GET" && path == "/v1/shapes") return "shape_list";
  if (method == "GET" && path == "/v1/sample") return "shape";
  if (method == "POST" && path == "/v1/shapes") return "create_shape_response";
  if (shapes && method == "POST" && ends("/remesh")) return "create_shape_response";
  if (shapes && method == "PUT" && ends("/pins")) return "pins_response";
  if (shapes && method == "PUT" && ends("/handles"))
    return status == 202 ? "job_accepted" : "handles_response";
  if (shapes && method == "POST" && ends("/deform")) return "deform_response";
  if (shapes && method == "POST" && ends("/render")) return "";
  if (shapes && method == "POST" && ends("/poses")) return "pose_response";
  if (shapes && method == "GET" && ends("/poses")) return "pose_list";
  if (shapes && method == "GET" && path.find("/poses/") != std::string::npos)
    return "pose_response";
  if (shapes && method == "POST" && ends("/interpolate")) return "interpolate_response";
  if (shapes && method == "GET" && ends("/weights")) return "weights_response";
  if (shapes && method == "GET" && ends(".png")) return "";
  if (shapes && method == "GET") return "shape";
  if (method == "GET" && path.rfind("/v1/jobs/", 0) == 0) return "job";
  return "";
}

std::string requestSchema(const std::string& method, const std::string& path) {
  if (method == "POST" && path == "/v1/shapes") return "create_shape_request";
  const bool handles = path.size() > 8 && path.compare(path.size() - 8, 8, "/handles") == 0;
  if (method == "PUT") return handles ? "handles_request" : "pins_request";
  const auto ends = [&](const std::string& suffix) {
    return path.size() > suffix.size() &&
           path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (method == "POST" && ends("/render")) return "render_request";
  if (method == "POST" && ends("/poses")) return "pose_request";
  if (method == "POST" && ends("/interpolate")) return "interpolate_request";
  if (method == "POST") return "deform_request";
  return "";
}

std::string withoutQuery(const std::string& path) { return path.substr(0, path.find('?')); }

/// Writes one message to $DEFORM_RESPONSE_DUMP_DIR, if set.
void record(const std::string& schema, const char* kind, const std::string& method,
            const std::string& path, int status, const Json& body) {
  const char* dir = std::getenv("DEFORM_RESPONSE_DUMP_DIR");
  if (!dir || !*dir || schema.empty()) return;
  // catch_discover_tests runs each test case in its own process: the pid
  // keeps the counters of concurrent processes apart.
  static std::atomic<int> counter{0};
  char name[64];
  std::snprintf(name, sizeof name, "%d%06d-%s.json", static_cast<int>(::getpid()), ++counter,
                schema.c_str());
  Json message = {
      {"schema", schema}, {"kind", kind}, {"method", method}, {"path", path}, {"body", body}};
  if (std::string(kind) == "response") message["status"] = status;
  std::filesystem::create_directories(dir);
  std::ofstream(std::filesystem::path(dir) / name) << message.dump(1);
}

bool isJson(const Reply& reply) {
  return reply.header("Content-Type").rfind("application/json", 0) == 0 && !reply.body.empty();
}

}  // namespace

// ------------------------------------------------------------------ TempDir

TempDir::TempDir() {
  std::random_device random;
  path_ = std::filesystem::temp_directory_path() /
          ("deform-test-" + std::to_string(::getpid()) + "-" + std::to_string(random()));
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

// --------------------------------------------------------------- TestServer

TestServer::TestServer(TestServerOptions options) {
  server::AppOptions app;
  if (options.dataDir.empty()) {
    ownDir_.emplace();
    options.dataDir = ownDir_->path();
  }
  app.dataDir = options.dataDir;
  app.webDir = options.webDir;
  app.createSample = false;
  app.backgroundWeightsWork = options.backgroundWeightsWork;
  app.limits.maxImagePixels = options.maxImagePixels;
  app.limits.maxFrameVertices = options.maxFrameVertices;
  app.limits.maxDenseEntries = options.maxDenseEntries;
  app.limits.maxWeightEntries = options.maxWeightEntries;
  app.flushInterval = options.flushInterval;
  app.limits.maxJobs = options.maxJobs;
  app.apiKey = options.apiKey;
  app.corsOrigins = options.corsOrigins;
  app.listShapes = options.listShapes;
  app_ = std::make_unique<server::App>(app);

  server::HttpServerOptions http;
  http.host = "127.0.0.1";
  http.port = 0;
  http.threads = options.threads;
  http.maxBodyBytes = options.maxBodyBytes;
  http.maxQueued = options.maxQueued;
  http.maxQueueWait = options.maxQueueWait;
  http.headerTimeout = options.headerTimeout;
  http.bodyTimeout = options.bodyTimeout;
  http.minBodyBytesPerSecond = options.minBodyBytesPerSecond;
  http.maxHeaderBytes = options.maxHeaderBytes;
  http.maxHeaderFields = options.maxHeaderFields;
  http.maxConnections = options.maxConnections;
  const server::Router* router = &app_->router();
  if (options.beforeHandling) {
    hooked_.setMiddleware([hook = options.beforeHandling, router](const server::Request& request,
                                                                  const server::Handler&) {
      hook(request);
      return router->handle(request);
    });
    router = &hooked_;
  }
  http_ = std::make_unique<server::HttpServer>(*router, http);
  app_->setHttpQueueStats(&http_->queueStats());
  http_->start();
}

TestServer::~TestServer() {
  http_.reset();
  app_.reset();
}

// ------------------------------------------------------------ ServerProcess

ServerProcess::ServerProcess(const std::filesystem::path& dataDir, int port,
                             std::vector<std::string> extraArgs, const std::filesystem::path& log)
    : port_(port) {
  std::vector<std::string> args = {DEFORM_SERVER_BINARY, "--host", "127.0.0.1"};
  args.insert(args.end(), {"--port", std::to_string(port), "--data-dir", dataDir.string()});
  args.insert(args.end(), extraArgs.begin(), extraArgs.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  REQUIRE(posix_spawn(&pid_, DEFORM_SERVER_BINARY, &actions, nullptr, argv.data(), environ) == 0);
  posix_spawn_file_actions_destroy(&actions);
  // Ready when /healthz answers (loading a large store takes a while).
  for (int k = 0; k < 300; ++k) {
    ApiClient probe(port_);
    if (probe.get("/healthz").status == 200) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  kill(SIGKILL);
  FAIL("deform-server did not start");
}

ServerProcess::~ServerProcess() { kill(SIGTERM); }

void ServerProcess::kill(int signal) {
  if (pid_ <= 0) return;
  ::kill(pid_, signal);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
}

void ServerProcess::signal(int signal) {
  if (pid_ > 0) ::kill(pid_, signal);
}

std::optional<int> ServerProcess::waitForExit(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return status;
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

int freePort() {
  // The OS picks a port for a throwaway server; it is free again afterwards.
  TestServer probe;
  return probe.port();
}

// -------------------------------------------------------------------- Reply

std::string Reply::header(const std::string& name) const {
  const auto same = [](unsigned char a, unsigned char b) {
    return std::tolower(a) == std::tolower(b);
  };
  for (const auto& [key, value] : headers)
    if (key.size() == name.size() && std::equal(key.begin(), key.end(), name.begin(), same))
      return value;
  return {};
}

Json Reply::json() const {
  Json parsed = Json::parse(body, nullptr, false);
  INFO("body: " << body.substr(0, 400));
  REQUIRE_FALSE(parsed.is_discarded());
  return parsed;
}

std::string Reply::errorField() const {
  const Json error = json().at("error");
  return error.contains("field") ? error["field"].get<std::string>() : "<none>";
}

std::string Reply::errorCode() const { return json().at("error").at("code").get<std::string>(); }

// ---------------------------------------------------------------- ApiClient

struct ApiClient::Connection {
  explicit Connection(int port) : client("127.0.0.1", port) {
    client.set_read_timeout(120, 0);
    client.set_write_timeout(120, 0);
  }

  Reply send(const std::string& method, const std::string& path, const std::string& body,
             const std::string& contentType, const Headers& headers) {
    httplib::Request request;
    request.method = method;
    request.path = path;
    request.headers.insert(headers.begin(), headers.end());
    request.body = body;
    if (!contentType.empty()) request.set_header("Content-Type", contentType);
    const httplib::Result result = client.send(request);
    // No Catch assertion here: clients also run on other threads, and
    // Catch's macros are for the test's own thread only.
    if (!result) {
      Reply failed;
      failed.body = method + " " + path + ": the connection failed (" +
                    httplib::to_string(result.error()) + ")";
      return failed;
    }
    Reply reply;
    reply.status = result->status;
    reply.body = result->body;
    reply.headers.insert(result->headers.begin(), result->headers.end());
    if (isJson(reply)) {
      const Json parsed = Json::parse(reply.body, nullptr, false);
      if (!parsed.is_discarded())
        record(responseSchema(method, withoutQuery(path), reply.status), "response", method,
               withoutQuery(path), reply.status, parsed);
    }
    return reply;
  }

  httplib::Client client;
};

ApiClient::ApiClient(int port) : connection_(std::make_unique<Connection>(port)) {}

ApiClient::~ApiClient() = default;

Reply ApiClient::get(const std::string& path, const Headers& headers) {
  return connection_->send("GET", path, "", "", headers);
}

Reply ApiClient::del(const std::string& path) {
  return connection_->send("DELETE", path, "", "", {});
}

Reply ApiClient::post(const std::string& path, const Json& body, const Headers& headers) {
  record(requestSchema("POST", withoutQuery(path)), "request", "POST", withoutQuery(path), 0, body);
  return connection_->send("POST", path, body.dump(), "application/json", headers);
}

Reply ApiClient::put(const std::string& path, const Json& body) {
  record(requestSchema("PUT", withoutQuery(path)), "request", "PUT", withoutQuery(path), 0, body);
  return connection_->send("PUT", path, body.dump(), "application/json", {});
}

Reply ApiClient::sendRaw(const std::string& method, const std::string& path,
                         const std::string& body, const std::string& contentType,
                         const Headers& headers) {
  return connection_->send(method, path, body, contentType, headers);
}

// ------------------------------------------------------------------ helpers

Json meshBody(const Mesh2& mesh, const std::string& name) {
  Json vertices = Json::array(), triangles = Json::array();
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    vertices.push_back({mesh.vertices(i, 0), mesh.vertices(i, 1)});
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    triangles.push_back({mesh.triangles(t, 0), mesh.triangles(t, 1), mesh.triangles(t, 2)});
  return {{"mesh", {{"vertices", vertices}, {"triangles", triangles}}}, {"name", name}};
}

Json pinsBody(const std::vector<int>& vertices) {
  Json pins = Json::array();
  for (int v : vertices) pins.push_back({{"vertex", v}});
  return {{"pins", pins}};
}

Json deformBody(const Eigen::MatrixX2d& targets, int iterations, double tolerance) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < targets.rows(); ++i) rows.push_back({targets(i, 0), targets(i, 1)});
  return {
      {"method", "arap"}, {"targets", rows}, {"iterations", iterations}, {"tolerance", tolerance}};
}

std::string createShape(ApiClient& client, const Mesh2& mesh, const std::string& name) {
  const Reply reply = client.post("/v1/shapes", meshBody(mesh, name));
  INFO(reply.body.substr(0, 400));
  REQUIRE(reply.status == 201);
  return reply.json().at("id").get<std::string>();
}

void setPins(ApiClient& client, const std::string& id, const std::vector<int>& vertices) {
  const Reply reply = client.put(shapePath(id, "/pins"), pinsBody(vertices));
  INFO(reply.body.substr(0, 400));
  REQUIRE(reply.status == 200);
}

Eigen::MatrixX2d matrixOf(const Json& rows) {
  Eigen::MatrixX2d M(static_cast<Eigen::Index>(rows.size()), 2);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    M(static_cast<Eigen::Index>(i), 0) = rows[i][0].get<double>();
    M(static_cast<Eigen::Index>(i), 1) = rows[i][1].get<double>();
  }
  return M;
}

Eigen::MatrixX2d rowsOf(const Eigen::MatrixX2d& V, const std::vector<int>& rows) {
  Eigen::MatrixX2d out(static_cast<Eigen::Index>(rows.size()), 2);
  for (std::size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = V.row(rows[i]);
  return out;
}

Eigen::MatrixX2d rigidMotion(const Eigen::MatrixX2d& V, double angle, const Eigen::Vector2d& centre,
                             const Eigen::Vector2d& shift) {
  Eigen::Matrix2d R;
  R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  Eigen::MatrixX2d out =
      ((V.rowwise() - centre.transpose()) * R.transpose()).rowwise() + (centre + shift).transpose();
  return out;
}

double maxDifference(const Eigen::MatrixX2d& A, const Eigen::MatrixX2d& B) {
  REQUIRE(A.rows() == B.rows());
  return A.rows() == 0 ? 0.0 : (A - B).cwiseAbs().maxCoeff();
}

Mesh2 bar(int ny) { return makeBar(ny); }

std::vector<int> barEndPins(int ny) {
  const int nx = 4 * (ny - 1) + 1;
  std::vector<int> pins;
  for (int j = 0; j < ny; ++j) pins.push_back(j * nx);
  for (int j = 0; j < ny; ++j) pins.push_back(j * nx + nx - 1);
  return pins;
}

Eigen::MatrixX2d barSwingTargets(int ny) {
  const Mesh2 mesh = bar(ny);
  const std::vector<int> pins = barEndPins(ny);
  Eigen::MatrixX2d targets = rowsOf(mesh.vertices, pins);
  const Eigen::MatrixX2d swung = rigidMotion(targets.bottomRows(ny), M_PI / 2,
                                             Eigen::Vector2d(0, 0.5), Eigen::Vector2d::Zero());
  targets.bottomRows(ny) = swung;
  return targets;
}

std::string shapePath(const std::string& id, const std::string& suffix) {
  return "/v1/shapes/" + id + suffix;
}

Json pointHandlesBody(const std::vector<int>& vertices) {
  Json handles = Json::array();
  for (int v : vertices) handles.push_back({{"type", "point"}, {"vertex", v}});
  return {{"handles", handles}};
}

Json lbsBody(const Json& transforms) { return {{"method", "lbs"}, {"transforms", transforms}}; }

Json matrixJson(const Eigen::Matrix<double, 2, 3>& A) {
  return Json::array(
      {Json::array({A(0, 0), A(0, 1), A(0, 2)}), Json::array({A(1, 0), A(1, 1), A(1, 2)})});
}

Json waitForJob(ApiClient& client, const std::string& job, std::vector<double>* progress) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (true) {
    const Reply reply = client.get("/v1/jobs/" + job);
    INFO(reply.body.substr(0, 400));
    REQUIRE(reply.status == 200);
    const Json body = reply.json();
    if (progress) progress->push_back(body["progress"].get<double>());
    if (body["status"] != "running") return body;
    REQUIRE(std::chrono::steady_clock::now() < deadline);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

Json setHandles(ApiClient& client, const std::string& id, const Json& body) {
  const Reply reply = client.put(shapePath(id, "/handles"), body);
  INFO(reply.body.substr(0, 400));
  if (reply.status == 200) return reply.json();
  REQUIRE(reply.status == 202);
  const Json done = waitForJob(client, reply.json()["job"].get<std::string>());
  INFO(done.dump().substr(0, 400));
  REQUIRE(done["status"] == "done");
  return done["result"];
}

// ------------------------------------------------------------------ JobGate

JobGate::JobGate(server::App& app) : opened_(promise_.get_future().share()) {
  std::shared_future<void> opened = opened_;
  app.jobs().submit([opened](const server::JobRegistry::Progress&) {
    opened.wait();
    return Json::object();
  });
}

JobGate::~JobGate() { open(); }

void JobGate::open() {
  if (open_) return;
  open_ = true;
  promise_.set_value();
}

void expectError(const Reply& reply, int status, const std::string& code,
                 const std::string& field) {
  INFO("body: " << reply.body);
  CHECK(reply.status == status);
  CHECK(reply.header("Content-Type") == "application/json");
  CHECK(reply.errorCode() == code);
  CHECK(reply.errorField() == field);
  CHECK_FALSE(reply.json()["error"]["message"].get<std::string>().empty());
}

}  // namespace deform::test

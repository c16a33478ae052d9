// The real deform-server binary stopped with SIGTERM or SIGINT: it stops
// accepting, finishes what is in flight, writes the store and exits 0.
#include <signal.h>
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <future>
#include <limits>
#include <optional>
#include <thread>

#include "core/mesh/shapes.h"
#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

using Clock = std::chrono::steady_clock;

/// A strip 40 long and 1 wide, 401×11 vertices, pinned at both ends.
Mesh2 strip() { return makeGrid(401, 11, 0, 0, 40, 1); }
std::vector<int> stripEndPins() {
  std::vector<int> pins;
  for (int j = 0; j < 11; ++j) pins.push_back(j * 401);
  for (int j = 0; j < 11; ++j) pins.push_back(j * 401 + 400);
  return pins;
}

/// Targets of stripEndPins: the left end at rest, the right end turned
/// half a turn over it, above the strip (`side` 1) or below it (−1). From
/// one bend to the other, ARAP's local-global iteration takes thousands of
/// iterations (about a millisecond each) before one no longer lowers the
/// energy.
Eigen::MatrixX2d bentTargets(int side) {
  Eigen::MatrixX2d targets = rowsOf(strip().vertices, stripEndPins());
  const Eigen::Vector2d centre(20, 0.5 + side * 20 / M_PI);
  targets.bottomRows(11) =
      rigidMotion(targets.bottomRows(11), M_PI, centre, Eigen::Vector2d::Zero()).eval();
  return targets;
}

/// How long the deform in flight should take: long enough to signal the
/// server while it runs, whatever the machine's load (the tests check that
/// it still runs 300 ms after it was sent).
constexpr double kInFlightMs = 2500;
/// A pinned vertex lands on its target up to the solver's rounding.
constexpr double kPinTolerance = 1e-9;
/// Time allowed from the end of the work in flight to the process's exit.
constexpr std::chrono::seconds kExitWithin{10};

/// An ARAP deform that runs all its `iterations`, or until an iteration no
/// longer lowers the energy: no acceleration, a tolerance of 0.
Json fullDeformBody(const Eigen::MatrixX2d& targets, int iterations) {
  Json body = deformBody(targets, iterations, 0);
  body["acceleration"] = "none";
  return body;
}

/// A reply and when it came.
struct TimedReply {
  Reply reply;
  Clock::time_point at;
};

/// Sends a POST from its own thread and client.
std::future<TimedReply> postAsync(int port, const std::string& path, const Json& body) {
  return std::async(std::launch::async, [port, path, body] {
    ApiClient client(port);
    Reply reply = client.post(path, body);
    return TimedReply{std::move(reply), Clock::now()};
  });
}

/// Checks an ARAP deform answer of the strip with its ends pinned:
/// complete, every vertex finite, the pins on their targets, the energy
/// never rising; returns its vertices.
Eigen::MatrixX2d checkedDeform(const Reply& reply, const Eigen::MatrixX2d& targets,
                               int iterations) {
  INFO(reply.body.substr(0, 400));
  REQUIRE(reply.status == 200);
  const Json body = reply.json();
  const Eigen::MatrixX2d vertices = matrixOf(body.at("vertices"));
  REQUIRE(vertices.rows() == strip().vertexCount());
  CHECK(vertices.allFinite());
  CHECK(maxDifference(rowsOf(vertices, stripEndPins()), targets) <= kPinTolerance);
  const int done = body.at("iterations").get<int>();
  CHECK(done >= 1);
  CHECK(done <= iterations);
  const std::vector<double> energy = body.at("energy").get<std::vector<double>>();
  CHECK(static_cast<int>(energy.size()) == done);
  int rises = 0;
  for (std::size_t k = 1; k < energy.size(); ++k) rises += energy[k] > energy[k - 1];
  CHECK(rises == 0);
  return vertices;
}

/// A session of the strip with its ends pinned; returns its id.
std::string pinnedStrip(ApiClient& client) {
  const std::string id = createShape(client, strip(), "shutdown strip");
  setPins(client, id, stripEndPins());
  return id;
}

/// Iterations of fullDeformBody that take about `ms` on this machine now:
/// the fastest per-iteration time of three deforms of the session, from one
/// bend to the other (after one that warms the server up), so that a burst
/// of load while measuring does not make the deform in flight short. They
/// leave it bent below, so that a deform to bentTargets(1) has work for
/// every iteration.
int iterationsLasting(ApiClient& client, const std::string& id, double ms) {
  const Reply warmUp = client.post(shapePath(id, "/deform"), fullDeformBody(bentTargets(1), 20));
  REQUIRE(warmUp.status == 200);
  double perIteration = std::numeric_limits<double>::infinity();
  for (const int side : {-1, 1, -1}) {
    const Reply reply = client.post(shapePath(id, "/deform"), fullDeformBody(bentTargets(side), 100));
    INFO(reply.body.substr(0, 400));
    REQUIRE(reply.status == 200);
    const Json body = reply.json();
    perIteration = std::min(perIteration, body["timing_ms"]["solve"].get<double>() /
                                              std::max(1, body["iterations"].get<int>()));
  }
  return static_cast<int>(std::clamp(std::ceil(ms / std::max(perIteration, 1e-3)), 200.0, 10000.0));
}

/// A pinned strip, and the iterations of a deform of it to bentTargets(1)
/// that lasts about kInFlightMs.
struct SlowStrip {
  std::string id;
  int iterations = 0;
};

/// Creates a SlowStrip on the server at `port`. The client that sets it up
/// is closed on return, so that no idle connection is open at the signal.
SlowStrip slowStrip(int port) {
  ApiClient client(port);
  SlowStrip slow;
  slow.id = pinnedStrip(client);
  slow.iterations = iterationsLasting(client, slow.id, kInFlightMs);
  return slow;
}

/// Starts the slow deform of the strip to bentTargets(1) from its own
/// thread, and gives the request time to reach a worker.
std::future<TimedReply> startSlowDeform(int port, const SlowStrip& slow) {
  std::future<TimedReply> inFlight = postAsync(port, shapePath(slow.id, "/deform"),
                                               fullDeformBody(bentTargets(1), slow.iterations));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  return inFlight;
}

/// Whether the request has not been answered yet.
bool stillRunning(const std::future<TimedReply>& request) {
  return request.wait_for(std::chrono::seconds(0)) == std::future_status::timeout;
}

/// What new connections met while a request was in flight.
struct Probes {
  /// When a connection was first refused.
  std::optional<Clock::time_point> firstRefused;
  /// Connections served after that.
  int servedAfterRefusal = 0;
};

/// Opens a new connection for GET /healthz every 20 ms or so until
/// `inFlight` is answered.
Probes probeUntilAnswered(int port, const std::future<TimedReply>& inFlight) {
  Probes probes;
  while (inFlight.wait_for(std::chrono::milliseconds(20)) == std::future_status::timeout) {
    ApiClient probe(port);
    const Reply reply = probe.get("/healthz");
    if (reply.status == 0 && !probes.firstRefused) probes.firstRefused = Clock::now();
    if (reply.status != 0 && probes.firstRefused) ++probes.servedAfterRefusal;
  }
  return probes;
}

/// Waits for the process to end and checks that it exited with status 0;
/// kills it if it has not ended within `within`.
void requireCleanExit(ServerProcess& server, std::chrono::milliseconds within) {
  const std::optional<int> status = server.waitForExit(within);
  if (!status) {
    server.kill(SIGKILL);
    FAIL("deform-server still ran " << within.count() << " ms after it was asked to stop");
  }
  REQUIRE(WIFEXITED(*status));
  CHECK(WEXITSTATUS(*status) == 0);
}

/// The session as GET /v1/shapes/{id} serves it.
Json servedShape(ApiClient& client, const std::string& id) {
  const Reply shape = client.get(shapePath(id));
  INFO(shape.body.substr(0, 400));
  REQUIRE(shape.status == 200);
  return shape.json();
}

/// The session's pose as a server restarted over `data` serves it.
Eigen::MatrixX2d poseAfterRestart(const TempDir& data, int port, const std::string& id) {
  ServerProcess server(data.path(), port);
  ApiClient client(port);
  return matrixOf(servedShape(client, id).at("pose"));
}

/// Polls the job until it has made progress or no longer runs (the test
/// fails after a minute); returns its last state.
Json waitForProgress(ApiClient& client, const std::string& job) {
  const Clock::time_point deadline = Clock::now() + std::chrono::seconds(60);
  Json state;
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const Reply poll = client.get("/v1/jobs/" + job);
    REQUIRE(poll.status == 200);
    state = poll.json();
    REQUIRE(Clock::now() < deadline);
  } while (state.at("status") == "running" && state.at("progress").get<double>() == 0);
  return state;
}

}  // namespace

TEST_CASE("A deform in flight at SIGTERM is answered in full while new connections are refused",
          "[http][shutdown]") {
  TempDir data;
  const int port = freePort();
  SlowStrip slow;
  Eigen::MatrixX2d answered;
  {
    ServerProcess server(data.path(), port);
    slow = slowStrip(port);
    std::future<TimedReply> inFlight = startSlowDeform(port, slow);
    REQUIRE(stillRunning(inFlight));
    server.signal(SIGTERM);
    const Clock::time_point signalled = Clock::now();

    // New connections while the deform runs: once one is refused, none is
    // served again.
    const Probes probes = probeUntilAnswered(port, inFlight);
    const TimedReply result = inFlight.get();
    INFO("iterations asked: " << slow.iterations);
    REQUIRE(probes.firstRefused.has_value());
    CHECK(probes.servedAfterRefusal == 0);
    CHECK(result.at > signalled);
    answered = checkedDeform(result.reply, bentTargets(1), slow.iterations);
    requireCleanExit(server, kExitWithin);
  }

  // The answer, finished after the signal, is the pose a restarted server serves.
  CHECK(maxDifference(poseAfterRestart(data, port, slow.id), answered) == 0);
}

TEST_CASE("More stop signals while the server drains change nothing", "[http][shutdown]") {
  TempDir data;
  const int port = freePort();
  SlowStrip slow;
  Eigen::MatrixX2d answered;
  {
    ServerProcess server(data.path(), port);
    slow = slowStrip(port);
    std::future<TimedReply> inFlight = startSlowDeform(port, slow);
    REQUIRE(stillRunning(inFlight));
    // Ctrl-C, and again, and a SIGTERM on top.
    server.signal(SIGINT);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    server.signal(SIGINT);
    server.signal(SIGTERM);
    answered = checkedDeform(inFlight.get().reply, bentTargets(1), slow.iterations);
    requireCleanExit(server, kExitWithin);
  }
  CHECK(maxDifference(poseAfterRestart(data, port, slow.id), answered) == 0);
}

TEST_CASE("A request queued behind a busy worker at SIGTERM is answered 503 and not applied",
          "[http][shutdown]") {
  TempDir data;
  const int port = freePort();
  const Eigen::MatrixX2d queuedTargets = bentTargets(-1);
  SlowStrip slow;
  Eigen::MatrixX2d inFlightPose;
  std::optional<Eigen::MatrixX2d> queuedPose;
  {
    ServerProcess server(data.path(), port, {"--threads", "1"});
    slow = slowStrip(port);
    std::future<TimedReply> inFlight = startSlowDeform(port, slow);
    // The only worker is busy: this one waits in the server's queue.
    std::future<TimedReply> queued =
        postAsync(port, shapePath(slow.id, "/deform"), deformBody(queuedTargets, 5));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    REQUIRE(stillRunning(inFlight));
    REQUIRE(stillRunning(queued));
    server.signal(SIGTERM);

    inFlightPose = checkedDeform(inFlight.get().reply, bentTargets(1), slow.iterations);
    const Reply queuedReply = queued.get().reply;
    INFO(queuedReply.body.substr(0, 400));
    // Turned away at once, while the one in flight goes on.
    CHECK(queuedReply.status == 503);
    CHECK(queuedReply.errorCode() == "shutting_down");
    CHECK(queuedReply.header("Retry-After") == "1");
    if (queuedReply.status == 200) queuedPose = checkedDeform(queuedReply, queuedTargets, 5);
    requireCleanExit(server, kExitWithin);
  }
  CHECK(maxDifference(poseAfterRestart(data, port, slow.id),
                      queuedPose ? *queuedPose : inFlightPose) == 0);
}

TEST_CASE("Deforms answered just before SIGTERM or SIGINT are served again after a restart",
          "[http][shutdown][persistence]") {
  const int stopSignal = GENERATE(SIGTERM, SIGINT);
  INFO("signal " << stopSignal);
  TempDir data;
  const int port = freePort();
  std::string id;
  Eigen::MatrixX2d last;
  {
    ServerProcess server(data.path(), port);
    // Kept open, and idle, across the signal: a kept-alive connection holds
    // the process for its keep-alive timeout at most.
    ApiClient client(port);
    id = pinnedStrip(client);
    for (const int side : {1, -1, 1}) {
      const Reply reply = client.post(shapePath(id, "/deform"), deformBody(bentTargets(side), 5));
      last = checkedDeform(reply, bentTargets(side), 5);
    }
    // Right after the last answer, most likely before the store's flusher
    // (once a second) has written it: then the exit does.
    server.signal(stopSignal);
    requireCleanExit(server, kExitWithin);
  }
  CHECK(maxDifference(poseAfterRestart(data, port, id), last) == 0);
}

TEST_CASE("A weights job running at SIGTERM does not hold the exit, and resumes after a restart",
          "[http][shutdown][jobs]") {
  TempDir data;
  const int port = freePort();
  // 99,382 vertices (629×158) × 8 handles along the middle row: a job of
  // half a minute or more on two cores.
  const Mesh2 mesh = bar(158);
  std::vector<int> row;
  for (const int column : {0, 90, 180, 270, 360, 450, 540, 628}) row.push_back(78 * 629 + column);
  const Json handles = pointHandlesBody(row);
  std::string id;
  Json accepted;
  {
    ServerProcess server(data.path(), port);
    ApiClient client(port);
    id = createShape(client, mesh, "shutdown job");
    const Reply put = client.put(shapePath(id, "/handles"), handles);
    INFO(put.body.substr(0, 400));
    REQUIRE(put.status == 202);
    accepted = put.json();
    // Signalled once the job works on the mesh.
    const Json state = waitForProgress(client, accepted.at("job").get<std::string>());
    REQUIRE(state.at("status") == "running");
    server.signal(SIGTERM);
    requireCleanExit(server, kExitWithin);
  }

  ServerProcess server(data.path(), port);
  ApiClient client(port);
  const Json shape = servedShape(client, id);
  CHECK(shape.at("handles") == accepted.at("handles"));
  // Not computed before the exit: restarted with the server, under a new id.
  REQUIRE_FALSE(shape.contains("weights"));
  REQUIRE(shape.contains("weights_job"));
  const std::string resumed = shape.at("weights_job").get<std::string>();
  const Reply job = client.get("/v1/jobs/" + resumed);
  REQUIRE(job.status == 200);
  CHECK(job.json().at("status") == "running");
  expectError(client.get(shapePath(id, "/weights")), 409, "weights_pending", "<none>");
  // The same handle set again is that job, not a second computation.
  const Reply again = client.put(shapePath(id, "/handles"), handles);
  REQUIRE(again.status == 202);
  CHECK(again.json().at("job") == resumed);
  // And the resumed job does not hold the exit either.
  server.signal(SIGTERM);
  requireCleanExit(server, kExitWithin);
}

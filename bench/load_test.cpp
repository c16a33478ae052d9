/// deform-load: a bounded load test of a real deform-server on loopback.
/// It starts the server, makes one bar session per client with both ends
/// pinned, and has every client drag its own session over its own keep-alive
/// connection for the given time, as the drag page would: mostly deforms with
/// targets moving a little each step, now and then a rendered picture, a
/// stored pose or a new pin set. Every answer is checked. It prints latency
/// percentiles per kind of request, throughput and the server's resident
/// memory over the run, and fails when any request failed or when memory
/// grew between the middle and the end of the run by more than
/// kRssGrowthFactor × middle + kRssGrowthSlackMiB.
///
///   deform-load [--duration 30] [--clients 32] [--vertices 1500] [--threads N]
///               [--server PATH] [--server-arg ARG]...

#include <sys/resource.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "bench/server_process.h"

// Last: cpp-httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen
// headers included after it.
#include <httplib.h>

namespace deform::bench {
namespace {

using Json = nlohmann::json;

constexpr int kDefaultDurationSeconds = 30;
constexpr int kDefaultClients = 32;
/// The bar nearest this size: 20 rows, 1,540 vertices.
constexpr int kDefaultVertices = 1500;

// The mix of one client, by its step number s (each client starts at a
// different s, so that the rarer requests of different clients do not line
// up): per kMixPeriod steps one PUT pins, two pose stores, five renders and
// 92 deforms.
constexpr int kMixPeriod = 100;
constexpr int kRenderEvery = 20;
constexpr int kPoseEvery = 50;
constexpr int kPinsEvery = 100;
constexpr int kStaggerSteps = 7;
static_assert(kMixPeriod % kRenderEvery == 0 && kMixPeriod % kPoseEvery == 0 &&
                  kMixPeriod % kPinsEvery == 0,
              "the mix repeats every kMixPeriod steps");

/// As the drag page sends: ARAP, 10 iterations, the default tolerance.
constexpr int kDeformIterations = 10;
/// The drag: the bar bent by θ·x/4 about (0, 0.5), θ swinging by ±60° over
/// kSwingPeriodSteps steps: at most 1.6° (0.11 units at the right end) per step.
constexpr double kSwingAmplitudeDegrees = 60;
constexpr int kSwingPeriodSteps = 240;
/// Width of the rendered pictures, px.
constexpr int kRenderWidth = 512;

/// A request waits at most this long for its answer; the server's own queue
/// gives up on a connection after 10 s.
constexpr int kReadTimeoutSeconds = 30;
constexpr int kConnectTimeoutSeconds = 10;
constexpr int kSampleIntervalMs = 1000;
/// Error messages printed in full; the others are only counted.
constexpr std::size_t kErrorsShown = 10;

/// Memory bound between the middle and the end of the run. The sessions'
/// caches (a pin factorization each, poses A and B) are built in their first
/// seconds; what grows after that is the allocator's: each worker thread's
/// malloc arena grows to the largest set of buffers it has held at once (a
/// deform's JSON, a render and its PNG), and those peaks are reached at
/// random, ever more rarely. Measured with 32 clients on 2 cores: about
/// 20 MiB in the first second, then about 1 MiB/s; 7–18 MiB over the second
/// half of a 30 s run (more with more worker threads); flat after about 40 s
/// (a 120 s run ended where it was at 40 s), and flat from the start with
/// MALLOC_ARENA_MAX=2. Hence 10 % + 16 MiB: 38–44 MiB at the sizes seen at
/// half time (215–280 MiB). A leak of one pose per deform (#V×2 doubles,
/// 24 KiB at 1,540 vertices, at about 180 deforms/s) adds over 60 MiB in the
/// second half and fails; a leak under about 8 KiB per request would pass.
constexpr double kRssGrowthFactor = 1.10;
constexpr double kRssGrowthSlackMiB = 16;

constexpr const char* kLoopback = "127.0.0.1";
constexpr const char* kJsonType = "application/json";

constexpr const char* kUsage =
    "usage: deform-load [--duration S] [--clients N] [--vertices N] [--threads N]\n"
    "                   [--server PATH] [--server-arg ARG]...\n"
    "  --duration S      seconds of load; default 30\n"
    "  --clients N       concurrent clients, one session and connection each; default 32\n"
    "  --vertices N      size of the bar (the nearest ny·(4(ny−1)+1)); default 1500\n"
    "  --threads N       the server's --threads; default: the server's default\n"
    "  --server PATH     deform-server binary; default the one built with this program\n"
    "  --server-arg ARG  one more argument for the server (repeatable)\n";

struct LoadOptions {
  int durationSeconds = kDefaultDurationSeconds;
  int clients = kDefaultClients;
  int vertices = kDefaultVertices;
  int threads = 0;  // 0: the server's default
  std::filesystem::path server = DEFORM_SERVER_BINARY;
  std::vector<std::string> serverArgs;
};

LoadOptions parseArguments(int argc, char** argv) {
  LoadOptions options;
  parseFlags(
      argc, argv,
      {positiveFlag("--duration", options.durationSeconds),
       positiveFlag("--clients", options.clients),
       positiveFlag("--vertices", options.vertices),
       positiveFlag("--threads", options.threads),
       {"--server", [&](const std::string& path) { options.server = path; }},
       {"--server-arg", [&](const std::string& arg) { options.serverArgs.push_back(arg); }}});
  return options;
}

/// Rows of the bar whose vertex count ny·(4ny−3) is nearest `vertices`.
int barRowsFor(int vertices) {
  const auto count = [](int ny) { return static_cast<long>(ny) * (4 * ny - 3); };
  int best = 2;
  for (int ny = 2; count(ny - 1) <= vertices; ++ny)
    if (std::labs(count(ny) - vertices) < std::labs(count(best) - vertices)) best = ny;
  return best;
}

// ------------------------------------------------------------ requests

enum class Kind { Deform, Render, Pose, Pins };
constexpr Kind kKinds[] = {Kind::Deform, Kind::Render, Kind::Pose, Kind::Pins};
constexpr int kKindCount = 4;

const char* kindName(Kind kind) {
  switch (kind) {
    case Kind::Deform:
      return "POST deform";
    case Kind::Render:
      return "GET render.png";
    case Kind::Pose:
      return "POST poses";
    case Kind::Pins:
      return "PUT pins";
  }
  return "?";
}

Kind kindOfStep(long step) {
  if (step % kPinsEvery == kPinsEvery - 1) return Kind::Pins;
  if (step % kPoseEvery == kPoseEvery / 2 - 1) return Kind::Pose;
  if (step % kRenderEvery == kRenderEvery / 2 - 1) return Kind::Render;
  return Kind::Deform;
}

/// The two pin sets a client alternates between: both end columns, and the
/// same with the middle of the top edge added.
struct PinSets {
  std::vector<int> ends;
  std::vector<int> endsAndMiddle;
};

PinSets pinSetsOf(const BarProblem& problem) {
  const int nx = 4 * (problem.ny - 1) + 1;
  PinSets sets{problem.pins, problem.pins};
  sets.endsAndMiddle.push_back((problem.ny - 1) * nx + (nx - 1) / 2);
  return sets;
}

/// Targets of `pins`: each pin turned by θ·x/4 about (0, 0.5), x its rest
/// abscissa, so the left end stays and the right end turns by θ.
Json bentTargets(const Mesh2& mesh, const std::vector<int>& pins, double thetaDegrees) {
  const Eigen::Vector2d centre(0, 0.5);
  Json targets = Json::array();
  for (int v : pins) {
    const Eigen::Vector2d rest = mesh.vertices.row(v).transpose();
    const Eigen::Rotation2Dd turn(thetaDegrees * M_PI / 180 * rest.x() / 4);
    const Eigen::Vector2d target = centre + turn * (rest - centre);
    targets.push_back({target.x(), target.y()});
  }
  return targets;
}

Json meshJson(const Mesh2& mesh) {
  Json vertices = Json::array(), triangles = Json::array();
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    vertices.push_back({mesh.vertices(i, 0), mesh.vertices(i, 1)});
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    triangles.push_back({mesh.triangles(t, 0), mesh.triangles(t, 1), mesh.triangles(t, 2)});
  return {{"vertices", vertices}, {"triangles", triangles}};
}

Json pinsJson(const std::vector<int>& pins) {
  Json list = Json::array();
  for (int v : pins) list.push_back({{"vertex", v}});
  return {{"pins", list}};
}

std::unique_ptr<httplib::Client> makeClient(int port) {
  auto client = std::make_unique<httplib::Client>(kLoopback, port);
  client->set_keep_alive(true);
  // Without it, Nagle's algorithm holds the body behind the headers until the
  // server's delayed ACK (about 40 ms per call on Linux).
  client->set_tcp_nodelay(true);
  client->set_connection_timeout(kConnectTimeoutSeconds, 0);
  client->set_read_timeout(kReadTimeoutSeconds, 0);
  client->set_write_timeout(kReadTimeoutSeconds, 0);
  return client;
}

/// Why a response is not the expected one, or "" when it is.
std::string checkVertices(const Json& vertices, std::size_t count) {
  if (!vertices.is_array()) return "no vertex array";
  if (vertices.size() != count)
    return std::to_string(vertices.size()) + " vertices, expected " + std::to_string(count);
  for (const Json& row : vertices) {
    if (!row.is_array() || row.size() != 2 || !row[0].is_number() || !row[1].is_number())
      return "a vertex is not two numbers";
    if (!std::isfinite(row[0].get<double>()) || !std::isfinite(row[1].get<double>()))
      return "a vertex is not finite";
  }
  return "";
}

std::string checkResponse(Kind kind, const httplib::Response& response, std::size_t vertexCount,
                          std::size_t pinCount) {
  // A pose store answers 201 the first time its name is used, then 200.
  const bool statusOk = response.status == 200 || (kind == Kind::Pose && response.status == 201);
  if (!statusOk)
    return "HTTP " + std::to_string(response.status) + " " + response.body.substr(0, 200);
  if (kind == Kind::Render) {
    static const std::string kPngSignature = "\x89PNG\r\n\x1a\n";
    if (response.get_header_value("Content-Type") != "image/png" ||
        response.body.compare(0, kPngSignature.size(), kPngSignature) != 0)
      return "not a PNG";
    return "";
  }
  const Json body = Json::parse(response.body, nullptr, false);
  if (body.is_discarded()) return "not JSON";
  if (kind == Kind::Pins) {
    const auto pins = body.find("pins");
    if (pins == body.end() || !pins->is_array() || pins->size() != pinCount)
      return "wrong pin list";
    return "";
  }
  const auto vertices = body.find("vertices");
  if (vertices == body.end()) return "no vertices";
  return checkVertices(*vertices, vertexCount);
}

// ------------------------------------------------------------ clients

struct Sample {
  Kind kind;
  /// Whether the request went out on a new connection: the first one, or
  /// the one after a reply with "Connection: close" or a failure.
  bool freshConnection;
  double ms;
};

struct Failure {
  /// Seconds since the start of the load.
  double at;
  std::string message;
};

struct ClientRecord {
  std::vector<Sample> samples;
  int errors[kKindCount] = {};
  /// By HTTP status (0: no response).
  std::map<int, int> statuses;
  /// The client's first kErrorsShown failures.
  std::vector<Failure> failures;
};

struct Shared {
  int port = 0;
  const BarProblem* problem = nullptr;
  PinSets pinSets;
  Clock::time_point start, deadline;
  std::atomic<long> answered{0};
};

/// One client dragging `sessionId` until the deadline, over one keep-alive
/// connection.
void runClient(Shared& shared, int index, const std::string& sessionId, ClientRecord& record) {
  const Mesh2& mesh = shared.problem->mesh;
  const std::size_t vertexCount = static_cast<std::size_t>(mesh.vertexCount());
  const std::string base = "/v1/shapes/" + sessionId;
  const std::string renderPath =
      base + "/render.png?width=" + std::to_string(kRenderWidth) + "&pins=true";
  const std::vector<int>* pins = &shared.pinSets.ends;
  auto client = makeClient(shared.port);
  bool fresh = true;
  int pinChanges = 0, poses = 0;
  for (long step = static_cast<long>(index) * kStaggerSteps; Clock::now() < shared.deadline;
       ++step) {
    const Kind kind = kindOfStep(step);
    const double theta = kSwingAmplitudeDegrees * std::sin(2 * M_PI * step / kSwingPeriodSteps);
    const std::vector<int>* nextPins = kind != Kind::Pins ? pins
                                       : ++pinChanges % 2 ? &shared.pinSets.endsAndMiddle
                                                          : &shared.pinSets.ends;
    std::string body;
    if (kind == Kind::Deform)
      body = Json{{"method", "arap"},
                  {"targets", bentTargets(mesh, *pins, theta)},
                  {"iterations", kDeformIterations}}
                 .dump();
    else if (kind == Kind::Pose)
      body = Json{{"name", poses++ % 2 ? "B" : "A"}}.dump();
    else if (kind == Kind::Pins)
      body = pinsJson(*nextPins).dump();
    const auto start = Clock::now();
    const httplib::Result result =
        kind == Kind::Deform ? client->Post(base + "/deform", body, kJsonType)
        : kind == Kind::Pose ? client->Post(base + "/poses", body, kJsonType)
        : kind == Kind::Pins ? client->Put(base + "/pins", body, kJsonType)
                             : client->Get(renderPath);
    const double ms = msSince(start);
    std::string error;
    if (!result) {
      error = httplib::to_string(result.error());
      ++record.statuses[0];
    } else {
      ++record.statuses[result->status];
      error = checkResponse(kind, *result, vertexCount, nextPins->size());
    }
    record.samples.push_back({kind, fresh, ms});
    shared.answered.fetch_add(1, std::memory_order_relaxed);
    if (error.empty()) {
      pins = nextPins;
    } else {
      ++record.errors[static_cast<int>(kind)];
      if (record.failures.size() < kErrorsShown) {
        const double at = msSince(shared.start) / 1000;
        record.failures.push_back({at, formatRatio(at) + " s, client " + std::to_string(index) +
                                           ", " + kindName(kind) + " (" + formatMs(ms) + " ms" +
                                           (fresh ? ", new connection" : "") + "): " + error});
      }
    }
    fresh = !result || result->get_header_value("Connection") == "close";
  }
}

// ------------------------------------------------------------ the server process

/// What /proc/<pid>/status says of the server.
struct ProcessStatus {
  /// VmRSS, MiB; NaN when it cannot be read (the process is gone).
  double rssMiB = NAN;
  int threads = 0;
};

ProcessStatus processStatus(pid_t pid) {
  ProcessStatus status;
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) status.rssMiB = std::stod(line.substr(6)) / 1024;
    if (line.rfind("Threads:", 0) == 0) status.threads = std::stoi(line.substr(8));
  }
  return status;
}

/// User + system CPU seconds of `pid` (fields 14 and 15 of /proc/pid/stat).
double cpuSeconds(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  const auto close = text.rfind(')');
  if (close == std::string::npos) return NAN;
  std::istringstream fields(text.substr(close + 2));
  std::string field;
  double ticks = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i)
    if (i >= 14) ticks += std::stod(field);
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

double ownCpuSeconds() {
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  const auto seconds = [](const timeval& t) { return t.tv_sec + t.tv_usec / 1e6; };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

struct MemorySample {
  /// Seconds since the start of the load.
  double at;
  ProcessStatus status;
  /// Requests answered so far.
  long answered;
};

/// Samples the server's status every kSampleIntervalMs until `stop`.
void sampleServer(pid_t pid, Clock::time_point start, const std::atomic<bool>& stop,
                  const std::atomic<long>& answered, std::vector<MemorySample>& samples) {
  auto next = start;
  while (!stop.load()) {
    next += std::chrono::milliseconds(kSampleIntervalMs);
    while (!stop.load() && Clock::now() < next)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (stop.load()) break;
    samples.push_back({msSince(start) / 1000, processStatus(pid), answered.load()});
  }
}

// ------------------------------------------------------------ report

/// Nearest-rank percentile of sorted samples.
double percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return NAN;
  const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size(), std::max<std::size_t>(rank, 1)) - 1];
}

/// Count, p50, p90, p99 and max of `ms`, after `first` cells.
std::vector<std::string> latencyRow(std::vector<std::string> first, std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  first.push_back(formatCount(static_cast<long>(ms.size())));
  for (double p : {0.50, 0.90, 0.99}) first.push_back(formatMs(percentile(ms, p)));
  first.push_back(formatMs(ms.empty() ? NAN : ms.back()));
  return first;
}

std::string mib(double value) {
  if (!std::isfinite(value)) return "–";
  std::ostringstream text;
  text.setf(std::ios::fixed);
  text.precision(1);
  text << value;
  return text.str();
}

/// The clients' records merged.
struct Totals {
  std::vector<double> byKind[kKindCount], fresh, reused, all;
  int errors[kKindCount] = {};
  int errorCount = 0;
  std::map<int, int> statuses;
  /// The first kErrorsShown failures in time.
  std::vector<Failure> failures;
};

Totals merge(const std::vector<ClientRecord>& records) {
  Totals totals;
  for (const ClientRecord& record : records) {
    for (const Sample& s : record.samples) {
      totals.byKind[static_cast<int>(s.kind)].push_back(s.ms);
      (s.freshConnection ? totals.fresh : totals.reused).push_back(s.ms);
      totals.all.push_back(s.ms);
    }
    for (int k = 0; k < kKindCount; ++k) totals.errors[k] += record.errors[k];
    for (const auto& [status, count] : record.statuses) totals.statuses[status] += count;
    totals.failures.insert(totals.failures.end(), record.failures.begin(), record.failures.end());
  }
  for (int e : totals.errors) totals.errorCount += e;
  std::sort(totals.failures.begin(), totals.failures.end(),
            [](const Failure& a, const Failure& b) { return a.at < b.at; });
  if (totals.failures.size() > kErrorsShown) totals.failures.resize(kErrorsShown);
  return totals;
}

void printRequests(const Totals& totals, double loadSeconds) {
  Table table({"request", "errors", "req/s", "count", "p50 ms", "p90 ms", "p99 ms", "max ms"});
  const auto addRow = [&](const std::string& name, const std::vector<double>& ms, int errors) {
    table.addRow(latencyRow(
        {name, formatCount(errors), formatRatio(static_cast<double>(ms.size()) / loadSeconds)},
        ms));
  };
  for (Kind kind : kKinds)
    addRow(kindName(kind), totals.byKind[static_cast<int>(kind)],
           totals.errors[static_cast<int>(kind)]);
  addRow("all", totals.all, totals.errorCount);
  std::cout << "\n" << table.toMarkdown();

  // httplib's server closes a kept-alive connection after a few requests
  // (keep_alive_max_count); the request after that waits for a worker like a
  // new client's.
  Table connections({"connection", "count", "p50 ms", "p90 ms", "p99 ms", "max ms"});
  connections.addRow(latencyRow({"new (first, or after Connection: close)"}, totals.fresh));
  connections.addRow(latencyRow({"kept alive"}, totals.reused));
  std::cout << "\n" << connections.toMarkdown();

  std::string statuses;
  for (const auto& [status, count] : totals.statuses)
    statuses += (statuses.empty() ? "" : ", ") +
                (status == 0 ? std::string("no response") : "HTTP " + std::to_string(status)) +
                " × " + formatCount(count);
  std::cout << "\nstatuses: " << statuses << "\n";
  if (totals.statuses.count(503))
    std::cout << "503 (the server's work queue was full, or a connection waited too long): "
              << formatCount(totals.statuses.at(503)) << "\n";
}

/// The server's memory between the start of the load, its middle and its end.
struct MemoryVerdict {
  double start = NAN, middle = NAN, end = NAN, peak = NAN, bound = NAN;
  int peakThreads = 0;
  bool stable = false;
};

MemoryVerdict judgeMemory(const ProcessStatus& atStart, const std::vector<MemorySample>& samples,
                          double durationSeconds) {
  MemoryVerdict verdict;
  verdict.start = verdict.peak = atStart.rssMiB;
  verdict.peakThreads = atStart.threads;
  double nearestMiddle = INFINITY;
  for (const MemorySample& s : samples) {
    if (s.at > durationSeconds + 0.5) break;  // clients finishing their last request
    verdict.end = s.status.rssMiB;
    verdict.peak = std::max(verdict.peak, s.status.rssMiB);
    verdict.peakThreads = std::max(verdict.peakThreads, s.status.threads);
    const double distance = std::abs(s.at - durationSeconds / 2);
    if (distance < nearestMiddle) nearestMiddle = distance, verdict.middle = s.status.rssMiB;
  }
  verdict.bound = verdict.middle * kRssGrowthFactor + kRssGrowthSlackMiB;
  verdict.stable = std::isfinite(verdict.end) && verdict.end <= verdict.bound;
  return verdict;
}

void printMemory(const MemoryVerdict& memory, const std::vector<MemorySample>& samples) {
  Table table({"server", "start of load", "middle", "end", "max", "bound on end"});
  table.addRow({"RSS MiB", mib(memory.start), mib(memory.middle), mib(memory.end), mib(memory.peak),
                mib(memory.bound)});
  std::cout << "\n" << table.toMarkdown();
  std::cout << "server threads at most: " << memory.peakThreads << "\n";
  std::cout << "\nby second (RSS MiB / requests answered in that second):";
  long before = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    std::cout << (i % 10 == 0 ? "\n " : "") << " " << mib(samples[i].status.rssMiB) << "/"
              << samples[i].answered - before;
    before = samples[i].answered;
  }
  std::cout << "\n";
}

// ------------------------------------------------------------ run

std::string createSession(httplib::Client& client, const BarProblem& problem,
                          const std::vector<int>& pins, int index) {
  const Json shape = {{"name", "load-" + std::to_string(index)}, {"mesh", meshJson(problem.mesh)}};
  const auto created = client.Post("/v1/shapes", shape.dump(), kJsonType);
  if (!created || created->status != 201)
    throw std::runtime_error(
        "POST /v1/shapes: " +
        (created ? "HTTP " + std::to_string(created->status) + " " + created->body.substr(0, 300)
                 : httplib::to_string(created.error())));
  const std::string id = Json::parse(created->body).at("id").get<std::string>();
  const auto pinned = client.Put("/v1/shapes/" + id + "/pins", pinsJson(pins).dump(), kJsonType);
  if (!pinned || pinned->status != 200)
    throw std::runtime_error("PUT pins: " + (pinned ? "HTTP " + std::to_string(pinned->status) +
                                                          " " + pinned->body.substr(0, 300)
                                                    : httplib::to_string(pinned.error())));
  return id;
}

void printSetup(const LoadOptions& options, const BarProblem& problem,
                const std::vector<std::string>& serverArgs) {
  std::string serverLine = options.server.string();
  for (const std::string& arg : serverArgs) serverLine += " " + arg;
  const int deforms =
      kMixPeriod - kMixPeriod / kRenderEvery - kMixPeriod / kPoseEvery - kMixPeriod / kPinsEvery;
  std::cout << "deform-load: " << options.clients << " clients, each dragging its own session "
            << "over one keep-alive connection, for " << options.durationSeconds << " s\n";
  std::cout << machineDescription();
  std::cout << "server: " << serverLine << (options.threads > 0 ? "" : " (its default --threads)")
            << "\n";
  std::cout << "shape: the bar, " << formatCount(problem.mesh.vertexCount()) << " vertices, "
            << formatCount(problem.mesh.triangleCount()) << " triangles; pins: both end columns ("
            << problem.pins.size() << "), alternating with those and the top middle\n";
  std::cout << "mix per client, every " << kMixPeriod << " steps: " << deforms
            << " × POST deform (JSON, arap, " << kDeformIterations
            << " iterations, targets moving ≤ "
            << formatRatio(kSwingAmplitudeDegrees * 2 * M_PI / kSwingPeriodSteps) << "° per step), "
            << kMixPeriod / kRenderEvery << " × GET render.png (" << kRenderWidth << " px wide), "
            << kMixPeriod / kPoseEvery << " × POST poses (A or B, replaced), "
            << kMixPeriod / kPinsEvery << " × PUT pins (the other pin set)\n";
}

int run(const LoadOptions& options) {
  const BarProblem problem = makeBarProblem(barRowsFor(options.vertices));
  std::vector<std::string> serverArgs;
  if (options.threads > 0) serverArgs = {"--threads", std::to_string(options.threads)};
  serverArgs.insert(serverArgs.end(), options.serverArgs.begin(), options.serverArgs.end());
  ServerProcess server(options.server, serverArgs);
  printSetup(options, problem, serverArgs);

  Shared shared;
  shared.port = server.port();
  shared.problem = &problem;
  shared.pinSets = pinSetsOf(problem);
  std::vector<std::string> sessions;
  {
    auto setup = makeClient(server.port());
    for (int c = 0; c < options.clients; ++c)
      sessions.push_back(createSession(*setup, problem, shared.pinSets.ends, c));
  }

  std::vector<ClientRecord> records(static_cast<std::size_t>(options.clients));
  std::vector<MemorySample> samples;
  std::atomic<bool> stopSampling{false};
  const ProcessStatus atStart = processStatus(server.pid());
  const double serverCpuStart = cpuSeconds(server.pid());
  const double ownCpuStart = ownCpuSeconds();
  shared.start = Clock::now();
  shared.deadline = shared.start + std::chrono::seconds(options.durationSeconds);
  std::thread sampler(sampleServer, server.pid(), shared.start, std::cref(stopSampling),
                      std::cref(shared.answered), std::ref(samples));
  std::vector<std::thread> clients;
  for (int c = 0; c < options.clients; ++c)
    clients.emplace_back(runClient, std::ref(shared), c, std::cref(sessions[c]),
                         std::ref(records[c]));
  for (std::thread& t : clients) t.join();
  const double loadSeconds = msSince(shared.start) / 1000;
  stopSampling = true;
  sampler.join();
  const double serverCpu = cpuSeconds(server.pid()) - serverCpuStart;
  const double ownCpu = ownCpuSeconds() - ownCpuStart;
  if (server.exited())
    throw std::runtime_error("the server exited during the load:\n" + server.log());

  const Totals totals = merge(records);
  printRequests(totals, loadSeconds);
  const MemoryVerdict memory = judgeMemory(atStart, samples, options.durationSeconds);
  printMemory(memory, samples);
  std::cout << "\nCPU over " << formatRatio(loadSeconds) << " s of load on "
            << std::thread::hardware_concurrency() << " cores: server " << formatRatio(serverCpu)
            << " s, load generator " << formatRatio(ownCpu) << " s\n";
  if (!totals.failures.empty()) {
    std::cout << "\nfirst failures:\n";
    for (const Failure& failure : totals.failures) std::cout << "  " << failure.message << "\n";
  }
  std::cout << "\n"
            << (totals.errorCount == 0 ? "ok" : "FAILED") << ": " << formatCount(totals.errorCount)
            << " failed requests of " << formatCount(static_cast<long>(totals.all.size())) << "\n"
            << (memory.stable ? "ok" : "FAILED") << ": RSS at the end " << mib(memory.end)
            << " MiB, bound " << formatRatio(kRssGrowthFactor) << " × " << mib(memory.middle)
            << " + " << mib(kRssGrowthSlackMiB) << " = " << mib(memory.bound) << " MiB\n";
  return totals.errorCount == 0 && memory.stable ? EXIT_SUCCESS : EXIT_FAILURE;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-load", kUsage, [&] { return run(parseArguments(argc, argv)); });
}

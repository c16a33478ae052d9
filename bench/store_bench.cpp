/// deform-store-bench: what keeping sessions costs, in a directory
/// (FileMedium) and in PostgreSQL (PgMedium), against the store they
/// replace, which rewrote a session's whole JSON file (encodeSessionFile +
/// writeFileAtomically) on every change and read every session file at
/// start-up. Two markdown tables, medians over repeats:
///
/// 1. Per-change write latency on grids of the given vertex counts, for a
///    pin change (4 pins), a stored pose, the weights of 4 handles (#V×4) and
///    a drag flush (a pose-only write): the whole JSON file (with the weights
///    side file for a weights change) against Medium::write of the change,
///    and the bytes each writes.
/// 2. Start-up with N stored sessions of the sample's size (a 41×11 grid):
///    decoding and checking every legacy file against constructing the
///    medium and the Store, listing a first page of 100 and finding one
///    session. Every start runs in a fresh process (this program, executed
///    again), which reports its time and resident memory.
///
///   deform-store-bench [--sizes 10000,100000] [--repeats 5] [--sessions 10000]
///                      [--postgres URL] [--dir DIR] [--quick]
///
/// Without --postgres or DEFORM_TEST_POSTGRES it starts a server with
/// tests/postgres/pg-server.sh; when there is none, the PostgreSQL columns
/// say why. Either way the run gets a database of its own, dropped after.
///
/// A start is measured by running this program again as
/// `deform-store-bench --measure-start KIND WHERE ID`, which prints the
/// start's times and resident memory on one line.

#include <sys/wait.h>

#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/bench_support.h"
#include "bench/postgres_scratch.h"
#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "server/session_file.h"
#include "server/store/file_medium.h"
#include "server/store/medium.h"
#include "server/store/pg_medium.h"
#include "server/store/store.h"

namespace deform::bench {
namespace {

namespace fs = std::filesystem;
using server::Medium;
using server::SessionDelta;
using server::StoredWeights;

constexpr const char* kUsage =
    "usage: deform-store-bench [--sizes LIST] [--repeats N] [--sessions N] [--postgres URL]\n"
    "                          [--dir DIR] [--quick]\n"
    "  --sizes LIST    vertex counts of the write benchmark's grids; default 10000,100000\n"
    "  --repeats N     writes of each change per store (starts: at most 3); default 5\n"
    "  --sessions N    stored sessions of the start-up benchmark; default 10000\n"
    "  --postgres URL  a PostgreSQL server to use (any database of it; the run creates its\n"
    "                  own and drops it); default $DEFORM_TEST_POSTGRES, else a server\n"
    "                  started with tests/postgres/pg-server.sh\n"
    "  --dir DIR       where the scratch files go; default the temporary directory\n"
    "  --quick         a smoke run: defaults of 500 vertices, 2 repeats, 50 sessions\n";

constexpr const char* kScript = DEFORM_SOURCE_DIR "/tests/postgres/pg-server.sh";
/// argv[1] of a start measured in a child process: KIND WHERE ID follow.
constexpr const char* kChildFlag = "--measure-start";
/// What precedes the child's figures on its standard output.
constexpr const char* kFiguresMark = "start figures:";
constexpr int kPageSize = 100;

struct StoreOptions {
  std::vector<int> sizes = {10000, 100000};
  int repeats = 5;
  int sessions = 10000;
  std::string postgres;
  std::string dir;
  bool quick = false;
};

StoreOptions parseArguments(int argc, char** argv) {
  StoreOptions options;
  if (const char* url = std::getenv("DEFORM_TEST_POSTGRES")) options.postgres = url;
  // --quick sets the defaults; the flags given with it still apply.
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--quick") {
      options.sizes = {500};
      options.repeats = 2;
      options.sessions = 50;
    }
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 4), positiveFlag("--repeats", options.repeats),
              positiveFlag("--sessions", options.sessions),
              textFlag("--postgres", options.postgres), textFlag("--dir", options.dir),
              switchFlag("--quick", options.quick)});
  return options;
}

// ------------------------------------------------------------ shared pieces

/// A grid of about `vertices` vertices over [0,4]×[0,1]: ny the largest
/// divisor of `vertices` up to √vertices (exactly `vertices` then), or
/// ⌈vertices/ny⌉ columns when there is none above 1.
Mesh2 gridOf(int vertices) {
  int ny = static_cast<int>(std::sqrt(static_cast<double>(vertices)));
  while (ny > 2 && vertices % ny != 0) --ny;
  if (vertices % ny != 0) ny = static_cast<int>(std::sqrt(static_cast<double>(vertices)));
  const int nx = (vertices + ny - 1) / ny;
  return makeGrid(nx, ny, 0, 0, 4, 1);
}

/// The sample shape's mesh: 451 vertices, as server/app.cpp makes it.
Mesh2 sampleMesh() { return makeGrid(41, 11, 200, 250, 600, 350); }

/// VmRSS of this process, KiB; −1 when it cannot be read.
long residentKiB() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

/// `count` distinct session ids (32 hex digits), the same in every run.
std::vector<std::string> sessionIds(int count) {
  std::mt19937_64 random(20240601);
  std::vector<std::string> ids;
  for (int i = 0; i < count; ++i) {
    char id[33];
    std::snprintf(id, sizeof id, "%016llx%016llx", static_cast<unsigned long long>(random()),
                  static_cast<unsigned long long>(random()));
    ids.emplace_back(id);
  }
  return ids;
}

/// Writes a file without flushing it to disk: for setting up what the
/// start-up benchmark reads, whose writing is not measured.
void writeWithoutSync(const fs::path& path, const std::string& content) {
  const fs::path temporary = path.string() + server::kTemporarySuffix;
  {
    std::ofstream out(temporary, std::ios::binary);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    if (!out) throw std::runtime_error("cannot write " + temporary.string());
  }
  fs::rename(temporary, path);
}

std::string formatBytes(double bytes) {
  return std::isfinite(bytes) && bytes >= 0 ? formatCount(std::lround(bytes)) : "–";
}

/// A ratio against the baseline: two decimals, or two significant digits
/// below 0.1 (0.0031), which two decimals would show as 0.00.
std::string formatShare(double ratio) {
  if (!std::isfinite(ratio) || ratio >= 0.1) return formatRatio(ratio);
  char text[32];
  std::snprintf(text, sizeof text, "%.2g", ratio);
  return text;
}

std::string formatMiB(double kib) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", kib / 1024);
  return text;
}

/// The PostgreSQL part of the run, or why there is none.
struct Postgres {
  std::unique_ptr<ScratchDatabase> database;
  std::string reason;

  /// A PgMedium on the run's database; null (and `reason` set) when it
  /// cannot be opened.
  std::unique_ptr<Medium> open() {
    if (!database) return nullptr;
    try {
      server::PgOptions options;
      options.url = database->url();
      return std::make_unique<server::PgMedium>(options);
    } catch (const std::exception& e) {
      reason = std::string("PgMedium could not be opened: ") + e.what();
      return nullptr;
    }
  }
};

Postgres openPostgres(const StoreOptions& options, const fs::path& scratch) {
  Postgres postgres;
  try {
    postgres.database = std::make_unique<ScratchDatabase>(
        options.postgres, kScript, scratch / "postgres",
        "deform_store_bench_" + std::to_string(::getpid()));
  } catch (const std::exception& e) {
    postgres.reason = e.what();
  }
  return postgres;
}

// ------------------------------------------------------------ per-change writes

enum class Change { Pins, StoredPose, Weights, DragFlush };

const char* nameOf(Change change) {
  switch (change) {
    case Change::Pins: return "pins (4)";
    case Change::StoredPose: return "stored pose";
    case Change::Weights: return "weights (#V×4)";
    case Change::DragFlush: return "drag flush (pose)";
  }
  return "";
}

/// A session in the state the changes are made on: 4 pins, a pose, 4 point
/// handles with their weights and one stored pose. Every changing part has
/// two variants, written in turn, so that every write changes something.
struct WriteSession {
  std::string id;
  Mesh2 mesh;
  MeshReport report;
  std::vector<MeshPin> pins[2];
  std::shared_ptr<const Eigen::MatrixX2d> poses[2];
  std::vector<Handle> handles;
  StoredWeights weights[2];
  /// checksumOf the weights file of each variant.
  std::string weightsChecksums[2];
};

WriteSession makeWriteSession(int vertices, const std::string& id) {
  WriteSession s;
  s.id = id;
  s.mesh = gridOf(vertices);
  s.report = validateMesh(s.mesh);
  const int V = s.mesh.vertexCount();
  // The vertices of the bottom row.
  const int nx =
      static_cast<int>((s.mesh.vertices.col(1).array() == s.mesh.vertices(0, 1)).count());
  s.pins[0] = vertexPins({0, nx - 1, V - nx, V - 1});
  s.pins[1] = vertexPins({1, nx - 2, V - nx + 1, V - 2});
  s.poses[0] = std::make_shared<const Eigen::MatrixX2d>(s.mesh.vertices.array() + 0.01);
  s.poses[1] = std::make_shared<const Eigen::MatrixX2d>(s.mesh.vertices * 1.01);
  const int middle = (V / nx / 2) * nx;
  for (int k = 0; k < 4; ++k) {
    Handle handle;
    handle.vertices = {middle + k * (nx - 1) / 3};
    handle.restFrom = handle.restTo = s.mesh.vertices.row(handle.vertices[0]).transpose();
    s.handles.push_back(handle);
  }
  Eigen::MatrixXd weights = Eigen::MatrixXd::Random(V, 4).cwiseAbs().array() + 0.01;
  weights = weights.array().colwise() / weights.rowwise().sum().array();
  s.weights[0].weights = weights;
  s.weights[1].weights = weights.rowwise().reverse();
  for (int v = 0; v < 2; ++v) {
    s.weights[v].report.iterations = 10;
    s.weightsChecksums[v] = server::checksumOf(server::encodeWeightsFile(s.weights[v].weights));
  }
  return s;
}

/// The delta that makes `change` with variant `v`.
SessionDelta deltaOf(const WriteSession& s, Change change, int v) {
  SessionDelta delta;
  switch (change) {
    case Change::Pins: delta.pins = &s.pins[v]; break;
    case Change::StoredPose: delta.poses["saved"] = s.poses[v].get(); break;
    case Change::Weights:
      delta.weightsOnly = true;
      delta.weights = &s.weights[v];
      break;
    case Change::DragFlush:
      delta.pose = s.poses[v].get();
      delta.poseFromDeform = true;
      break;
  }
  return delta;
}

/// The whole session, variant 0, as the first write after the insert.
SessionDelta wholeDelta(const WriteSession& s) {
  SessionDelta delta;
  delta.pins = &s.pins[0];
  delta.pose = s.poses[0].get();
  delta.handles = &s.handles;
  delta.weights = &s.weights[0];
  delta.poses["saved"] = s.poses[0].get();
  return delta;
}

/// What a change cost before: the whole session file rewritten (and the
/// weights file first, for a weights change).
/// @return the bytes written
std::size_t writeWholeFile(const WriteSession& s, Change change, int v, const fs::path& dir) {
  std::size_t bytes = 0;
  server::WeightsRecord weights{s.weightsChecksums[v], s.weights[v].report};
  if (change == Change::Weights) {
    const std::string file = server::encodeWeightsFile(s.weights[v].weights);
    server::writeFileAtomically(dir / (s.id + ".weights"), file);
    weights.checksum = server::checksumOf(file);
    bytes += file.size();
  }
  const std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses{{"saved", s.poses[v]}};
  const std::string text =
      server::encodeSessionFile(s.id, "bench", s.mesh, s.pins[v], *s.poses[v],
                                change == Change::DragFlush, s.handles, &weights, nullptr, &poses);
  server::writeFileAtomically(dir / (s.id + ".json"), text);
  return bytes + text.size();
}

/// A medium holding one WriteSession, and the bytes it writes.
struct WriteTarget {
  std::unique_ptr<Medium> medium;
  std::string sessionId;
  std::uint64_t version = 0;
  /// Bytes written so far (the directory: through its WriteFile), or null.
  std::shared_ptr<std::atomic<std::size_t>> written;
  /// The database whose WAL is counted (PostgreSQL), or null.
  ScratchDatabase* database = nullptr;

  void insert(const WriteSession& s) {
    server::NewSession session;
    session.summary = {s.id, "bench", s.mesh.vertexCount(), s.mesh.triangleCount(),
                       s.report.componentCount};
    session.mesh = &s.mesh;
    medium->insert(session);
    version = 1;
    write(wholeDelta(s));
  }

  void write(const SessionDelta& delta) {
    if (medium->write(sessionId, version, delta) != Medium::Outcome::Written)
      throw std::runtime_error("a write of session " + sessionId + " was not made");
    ++version;
  }
};

/// Medians of one change on one store.
struct WriteFigures {
  double ms = NAN;
  double bytes = NAN;
};

/// One row of the write table: `change` made `repeats` times on each store,
/// in turn, so that they share the machine's ups and downs.
std::vector<WriteFigures> measureChange(const WriteSession& s, Change change, int repeats,
                                        const fs::path& todayDir,
                                        std::vector<WriteTarget*> targets) {
  std::vector<std::vector<double>> ms(targets.size() + 1), bytes(targets.size() + 1);
  for (int r = 0; r < repeats; ++r) {
    const int v = (r + 1) % 2;
    auto start = Clock::now();
    bytes[0].push_back(static_cast<double>(writeWholeFile(s, change, v, todayDir)));
    ms[0].push_back(msSince(start));
    const SessionDelta delta = deltaOf(s, change, v);
    for (std::size_t t = 0; t < targets.size(); ++t) {
      WriteTarget& target = *targets[t];
      const std::size_t before = target.written ? target.written->load() : 0;
      const std::string wal = target.database ? target.database->walPosition() : "";
      start = Clock::now();
      target.write(delta);
      ms[t + 1].push_back(msSince(start));
      if (target.written) bytes[t + 1].push_back(static_cast<double>(*target.written - before));
      if (target.database) {
        const std::int64_t walBytes = target.database->walBytesSince(wal);
        if (walBytes >= 0) bytes[t + 1].push_back(static_cast<double>(walBytes));
      }
    }
  }
  std::vector<WriteFigures> figures;
  for (std::size_t t = 0; t < ms.size(); ++t) figures.push_back({median(ms[t]), median(bytes[t])});
  return figures;
}

std::string measureWrites(const StoreOptions& options, const fs::path& scratch, Postgres& pg) {
  Table table({"vertices", "change", "today (whole JSON file) ms", "directory ms",
               "PostgreSQL ms", "directory / today", "PostgreSQL / today", "today bytes",
               "directory bytes", "PostgreSQL WAL bytes"});
  const std::vector<std::string> ids = sessionIds(static_cast<int>(options.sizes.size()));
  for (std::size_t i = 0; i < options.sizes.size(); ++i) {
    const WriteSession s = makeWriteSession(options.sizes[i], ids[i]);
    std::cerr << "writes: " << formatCount(s.mesh.vertexCount()) << " vertices...\n";
    const fs::path todayDir = scratch / ("today-" + std::to_string(i));
    fs::create_directories(todayDir);
    WriteTarget directory;
    directory.written = std::make_shared<std::atomic<std::size_t>>(0);
    directory.medium = std::make_unique<server::FileMedium>(
        scratch / ("directory-" + std::to_string(i)),
        [written = directory.written](const fs::path& path, const std::string& content) {
          server::writeFileAtomically(path, content);
          *written += content.size();
        });
    WriteTarget postgres;
    postgres.medium = pg.open();
    postgres.database = pg.database.get();
    std::vector<WriteTarget*> targets{&directory};
    if (postgres.medium) targets.push_back(&postgres);
    for (WriteTarget* target : targets) {
      target->sessionId = s.id;
      target->insert(s);
    }
    for (Change change : {Change::Pins, Change::StoredPose, Change::Weights, Change::DragFlush}) {
      const std::vector<WriteFigures> f =
          measureChange(s, change, options.repeats, todayDir, targets);
      const WriteFigures none;
      const WriteFigures& p = f.size() > 2 ? f[2] : none;
      table.addRow({formatCount(s.mesh.vertexCount()), nameOf(change), formatMs(f[0].ms),
                    formatMs(f[1].ms), std::isfinite(p.ms) ? formatMs(p.ms) : "–",
                    formatShare(f[1].ms / f[0].ms), formatShare(p.ms / f[0].ms),
                    formatBytes(f[0].bytes), formatBytes(f[1].bytes), formatBytes(p.bytes)});
    }
    if (postgres.medium) postgres.medium->remove(s.id);
  }
  return table.toMarkdown();
}

// ------------------------------------------------------------ start-up

/// What one start, measured in its own process, reports.
struct StartFigures {
  /// Constructing the store (today: reading every file), the first page,
  /// finding one session.
  double openMs = NAN, pageMs = NAN, findMs = NAN;
  /// VmRSS when the child began measuring and after the find, KiB.
  double rssStartKiB = NAN, rssEndKiB = NAN;

  double firstAnswerMs() const { return openMs + pageMs + findMs; }
};

/// Today's start: every legacy file of `dir` read, decoded and its mesh
/// checked (as FileStore's start-up did), and kept.
StartFigures startToday(const fs::path& dir, const std::string& id) {
  StartFigures figures;
  auto start = Clock::now();
  std::map<std::string, server::SessionRecord> sessions;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    server::SessionRecord record = server::decodeSessionFile(server::readFile(entry.path()));
    validateMesh(record.mesh);
    std::string key = record.id;
    sessions.emplace(std::move(key), std::move(record));
  }
  figures.openMs = msSince(start);
  start = Clock::now();
  std::vector<server::SessionSummary> page;
  for (auto it = sessions.begin(); it != sessions.end() && page.size() < kPageSize; ++it)
    page.push_back({it->first, it->second.name, it->second.mesh.vertexCount(),
                    it->second.mesh.triangleCount(), 1});
  figures.pageMs = msSince(start);
  start = Clock::now();
  if (!sessions.count(id)) throw std::runtime_error("session " + id + " was not read");
  figures.findMs = msSince(start);
  return figures;
}

/// A start of the Store on `medium`: constructed, a first page, one find.
StartFigures startStore(const std::function<std::unique_ptr<Medium>()>& medium,
                        const std::string& id) {
  StartFigures figures;
  auto start = Clock::now();
  server::Store store(medium());
  figures.openMs = msSince(start);
  start = Clock::now();
  const server::SummaryPage page = store.page(kPageSize, "");
  figures.pageMs = msSince(start);
  if (page.sessions.empty()) throw std::runtime_error("the first page lists no session");
  start = Clock::now();
  if (!store.find(id)) throw std::runtime_error("session " + id + " was not found");
  figures.findMs = msSince(start);
  return figures;
}

/// The child's side: measures one start of `kind` ("today", "directory" or
/// "postgres") on `where` (a directory or a URL) and prints its figures.
int measureStartHere(const std::string& kind, const std::string& where, const std::string& id) {
  const long rssStart = residentKiB();
  StartFigures figures;
  if (kind == "today") {
    figures = startToday(where, id);
  } else if (kind == "directory") {
    figures = startStore([&] { return std::make_unique<server::FileMedium>(where); }, id);
  } else if (kind == "postgres") {
    figures = startStore(
        [&] {
          server::PgOptions options;
          options.url = where;
          return std::make_unique<server::PgMedium>(options);
        },
        id);
  } else {
    throw std::runtime_error("unknown start " + kind);
  }
  // After the store's log lines (sessions converted, say), which share the output.
  std::printf("%s %.6f %.6f %.6f %ld %ld\n", kFiguresMark, figures.openMs, figures.pageMs,
              figures.findMs,
              rssStart, residentKiB());
  return 0;
}

/// Runs this program again to measure one start in a fresh process.
/// @throws std::runtime_error when the child fails
StartFigures measureStartInChild(const std::string& kind, const std::string& where,
                                 const std::string& id) {
  int out[2];
  if (::pipe(out) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::close(out[0]);
    ::close(out[1]);
    const std::string self = fs::read_symlink("/proc/self/exe").string();
    const char* argv[] = {self.c_str(), kChildFlag, kind.c_str(), where.c_str(), id.c_str(),
                          nullptr};
    ::execv(self.c_str(), const_cast<char* const*>(argv));
    std::_Exit(127);
  }
  ::close(out[1]);
  std::string output;
  char buffer[256];
  for (ssize_t n; (n = ::read(out[0], buffer, sizeof buffer)) > 0;)
    output.append(buffer, static_cast<std::size_t>(n));
  ::close(out[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  StartFigures figures;
  const std::size_t mark = output.rfind(kFiguresMark);
  std::istringstream in(mark == std::string::npos ? std::string()
                                                  : output.substr(mark + std::strlen(kFiguresMark)));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 ||
      !(in >> figures.openMs >> figures.pageMs >> figures.findMs >> figures.rssStartKiB >>
        figures.rssEndKiB))
    throw std::runtime_error("the " + kind + " start failed (its messages are above)");
  return figures;
}

/// Medians of `repeats` starts, each finding another of `ids`.
StartFigures medianStart(const std::string& kind, const std::string& where,
                         const std::vector<std::string>& ids, int repeats) {
  std::vector<double> open, page, find, rssStart, rssEnd;
  for (int r = 0; r < repeats; ++r) {
    const std::size_t pick = (static_cast<std::size_t>(r) * 7919 + ids.size() / 2) % ids.size();
    const StartFigures f = measureStartInChild(kind, where, ids[pick]);
    open.push_back(f.openMs);
    page.push_back(f.pageMs);
    find.push_back(f.findMs);
    rssStart.push_back(f.rssStartKiB);
    rssEnd.push_back(f.rssEndKiB);
  }
  return {median(open), median(page), median(find), median(rssStart), median(rssEnd)};
}

/// Stores the sample mesh under every id, two threads at a time.
void insertSessions(Medium& medium, const std::vector<std::string>& ids, const Mesh2& mesh,
                    const MeshReport& report) {
  std::vector<std::thread> threads;
  std::vector<std::exception_ptr> errors(2);
  for (int t = 0; t < 2; ++t)
    threads.emplace_back([&, t] {
      try {
        for (std::size_t i = static_cast<std::size_t>(t); i < ids.size(); i += 2) {
          server::NewSession session;
          session.summary = {ids[i], "sample", mesh.vertexCount(), mesh.triangleCount(),
                             report.componentCount};
          session.mesh = &mesh;
          medium.insert(session);
        }
      } catch (...) {
        errors[t] = std::current_exception();
      }
    });
  for (std::thread& thread : threads) thread.join();
  for (const std::exception_ptr& error : errors)
    if (error) std::rethrow_exception(error);
}

void addStartRow(Table& table, const std::string& what, const StartFigures& f,
                 const StartFigures& today) {
  const double growth = f.rssEndKiB - f.rssStartKiB;
  table.addRow({what, formatMs(f.firstAnswerMs()), formatMs(f.openMs), formatMs(f.pageMs),
                formatMs(f.findMs), formatShare(f.firstAnswerMs() / today.firstAnswerMs()),
                formatMiB(f.rssEndKiB), formatMiB(growth),
                formatShare(growth / (today.rssEndKiB - today.rssStartKiB))});
}

std::string measureStarts(const StoreOptions& options, const fs::path& scratch, Postgres& pg) {
  const int repeats = std::min(options.repeats, 3);
  const std::vector<std::string> ids = sessionIds(options.sessions);
  Mesh2 mesh = sampleMesh();
  const MeshReport report = validateMesh(mesh);

  std::cerr << "start-up: writing " << formatCount(options.sessions) << " legacy files...\n";
  const fs::path legacy = scratch / "legacy" / "shapes";
  fs::create_directories(legacy);
  for (const std::string& id : ids)
    writeWithoutSync(legacy / (id + ".json"),
                     server::encodeSessionFile(id, "sample", mesh, {}, mesh.vertices, false));
  std::cerr << "start-up: today...\n";
  const StartFigures today = medianStart("today", legacy.string(), ids, repeats);

  // FileMedium reads FileStore's files as they are, and converts each when
  // it is first read: the first start after upgrading.
  std::cerr << "start-up: directory on the legacy files...\n";
  const StartFigures upgrade =
      medianStart("directory", (scratch / "legacy").string(), ids, repeats);

  std::cerr << "start-up: inserting into a directory...\n";
  const fs::path directory = scratch / "directory";
  {
    server::FileMedium medium(directory, writeWithoutSync);
    insertSessions(medium, ids, mesh, report);
  }
  std::cerr << "start-up: directory...\n";
  const StartFigures files = medianStart("directory", directory.string(), ids, repeats);

  Table table({"start with " + formatCount(options.sessions) + " sessions",
               "first answer ms", "open ms", "page(100) ms", "find ms", "/ today",
               "VmRSS MiB", "RSS growth MiB", "growth / today"});
  addStartRow(table, "today (read every JSON file)", today, today);
  addStartRow(table, "directory (FileMedium + Store)", files, today);
  addStartRow(table, "directory on the legacy files (first start after upgrading)", upgrade,
              today);
  if (std::unique_ptr<Medium> medium = pg.open()) {
    std::cerr << "start-up: inserting into PostgreSQL...\n";
    insertSessions(*medium, ids, mesh, report);
    medium.reset();
    std::cerr << "start-up: PostgreSQL...\n";
    addStartRow(table, "PostgreSQL (PgMedium + Store)",
                medianStart("postgres", pg.database->url(), ids, repeats), today);
  }
  return table.toMarkdown();
}

// ------------------------------------------------------------ the program

int run(const StoreOptions& options) {
  std::cout << "deform-store-bench: keeping sessions in a directory and in PostgreSQL, against "
               "rewriting each session's whole JSON file\n"
            << machineDescription() << "\n";
  const fs::path scratch =
      fs::path(options.dir.empty() ? fs::temp_directory_path().string() : options.dir) /
      ("deform-store-bench." + std::to_string(::getpid()));
  fs::create_directories(scratch);
  struct Cleanup {
    fs::path path;
    ~Cleanup() {
      std::error_code ignored;
      fs::remove_all(path, ignored);
    }
  } cleanup{scratch};
  Postgres pg = openPostgres(options, scratch);
  const auto notMeasured = [&] {
    if (!pg.reason.empty()) std::cout << "PostgreSQL: not measured (" << pg.reason << ")\n";
  };

  std::cout << "## Per-change write latency (medians of " << options.repeats << ")\n\n"
            << measureWrites(options, scratch, pg) << "\n";
  notMeasured();
  std::cout << "today: encodeSessionFile of the whole session (mesh, pins, pose, 4 handles, "
               "one stored pose) and writeFileAtomically, plus the weights file for a weights "
               "change; directory: FileMedium::write of the change (bytes: the files it wrote); "
               "PostgreSQL: PgMedium::write (bytes: WAL the server wrote meanwhile).\n\n";

  std::cout << "## Start-up with " << formatCount(options.sessions) << " stored sessions of "
            << sampleMesh().vertexCount() << " vertices (medians of "
            << std::min(options.repeats, 3) << ", each in a fresh process)\n\n"
            << measureStarts(options, scratch, pg) << "\n";
  notMeasured();
  std::cout << "today: every legacy session file read, decoded (decodeSessionFile) and its "
               "mesh checked (validateMesh), as FileStore did before answering; directory and "
               "PostgreSQL: the medium and Store constructed, page(100, \"\") and one find. "
               "The files were just written, so they are in the page cache (a warm start). "
               "RSS growth: VmRSS after the find less VmRSS when the process began measuring.\n";
  return 0;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  if (argc == 5 && std::string(argv[1]) == kChildFlag)
    return benchMain("deform-store-bench", kUsage,
                     [&] { return measureStartHere(argv[2], argv[3], argv[4]); });
  return benchMain("deform-store-bench", kUsage, [&] { return run(parseArguments(argc, argv)); });
}

// What PgMedium does beyond the behaviour every medium shares: other
// replicas' writes seen through notifications, compare and swap in the
// database, recovery after the database restarts, idle expiry and leases.
//
// Needs a PostgreSQL server where databases may be created: the libpq URL in
// DEFORM_TEST_POSTGRES (the ctest fixture starts one). Each test case makes a
// database of its own and drops it afterwards. The restart case also needs
// the server's data directory in DEFORM_TEST_POSTGRES_DATA.
#include "server/store/pg_medium.h"

#include <pwd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <thread>

#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "pins_test_support.h"
#include "server/session_file.h"
#include "server/store/pg_connection.h"

using namespace deform;
using namespace deform::server;
using namespace std::chrono_literals;

namespace {

/// Generous: the machine is shared and noisy.
constexpr auto kPatience = 20s;

std::string serverUrl() {
  const char* url = std::getenv("DEFORM_TEST_POSTGRES");
  if (!url || !*url)
    FAIL(
        "this test needs the PostgreSQL fixture: DEFORM_TEST_POSTGRES must hold the libpq URL "
        "of a server where test databases may be created");
  return url;
}

/// `url` naming database `database` instead of its own.
std::string withDatabase(const std::string& url, const std::string& database) {
  const std::size_t scheme = url.find("://");
  if (scheme == std::string::npos) return url + " dbname=" + database;
  const std::size_t path = url.find('/', scheme + 3);
  const std::size_t query = url.find('?', scheme + 3);
  if (path == std::string::npos || (query != std::string::npos && path > query)) {
    const std::size_t at = query == std::string::npos ? url.size() : query;
    return url.substr(0, at) + "/" + database + url.substr(at);
  }
  const std::size_t end = query == std::string::npos ? url.size() : query;
  return url.substr(0, path + 1) + database + url.substr(end);
}

/// A database of its own for one test case, dropped at its end.
class ScratchDatabase {
 public:
  ScratchDatabase() : admin_(pg::ConnectOptions{serverUrl()}) {
    std::random_device random;
    name_ = "deform_t_" + std::to_string(random()) + std::to_string(random());
    admin_.run(("CREATE DATABASE " + name_).c_str());
    url_ = withDatabase(serverUrl(), name_);
  }
  ~ScratchDatabase() {
    const std::string drop = "DROP DATABASE IF EXISTS " + name_ + " WITH (FORCE)";
    // Twice: after a restart of the server the first use finds the
    // connection lost.
    for (int attempt = 0; attempt < 2; ++attempt) {
      try {
        admin_.run(drop.c_str());
        return;
      } catch (const StorageError&) {
      }
    }
  }
  PgOptions options() const {
    PgOptions options;
    options.url = url_;
    options.connections = 2;
    return options;
  }
  /// A connection to the database itself, for what the medium does not do.
  pg::Connection connection() const { return pg::Connection(pg::ConnectOptions{url_}); }

 private:
  pg::Connection admin_;
  std::string name_, url_;
};

/// Whether `condition` holds within kPatience.
bool eventually(const std::function<bool()>& condition) {
  const auto deadline = std::chrono::steady_clock::now() + kPatience;
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return condition();
}

struct Shape {
  Shape() : mesh(makeBar(3)) { validateMesh(mesh); }
  NewSession session(const std::string& id, bool keep = false) const {
    NewSession session;
    session.summary = {id, "bar " + id, mesh.vertexCount(), mesh.triangleCount(), 1};
    session.mesh = &mesh;
    session.keep = keep;
    return session;
  }
  Mesh2 mesh;
};

SessionDelta pinsDelta(const std::vector<MeshPin>& pins) {
  SessionDelta delta;
  delta.pins = &pins;
  return delta;
}

/// Two replicas on a database of their own, the reader listening, and
/// session "a" inserted by the writer.
struct Replicas {
  Replicas() : writer(database.options()), reader(database.options()) {
    REQUIRE(eventually([&] { return reader.listening(); }));
    writer.insert(shape.session("a"));
  }
  ScratchDatabase database;
  Shape shape;
  PgMedium writer, reader;
};

/// The server's data directory, as a real path: the fixture may keep it
/// behind a link in a folder the server's user cannot enter
/// (tests/postgres/pg-server.sh), and pg_ctl runs as that user.
std::string dataDir() {
  return std::filesystem::canonical(std::getenv("DEFORM_TEST_POSTGRES_DATA")).string();
}

/// Runs pg_ctl (as the data directory's owner when run as root).
void pgCtl(const std::string& arguments) {
  const std::string data = dataDir();
  const char* bin = std::getenv("DEFORM_TEST_POSTGRES_BIN");
  const std::string pgCtl =
      std::string(bin && *bin ? bin : "/usr/lib/postgresql/15/bin") + "/pg_ctl";
  std::string command = pgCtl + " -D '" + data + "' -w " + arguments + " >/dev/null";
  struct stat info {};
  if (::geteuid() == 0 && ::stat(data.c_str(), &info) == 0 && info.st_uid != 0)
    if (const passwd* owner = ::getpwuid(info.st_uid))
      command = std::string("runuser -u ") + owner->pw_name + " -- " + command;
  INFO(command);
  REQUIRE(std::system(command.c_str()) == 0);
}

/// The options the running server was started with (postmaster.opts holds
/// its command line), to start it again the same way.
std::string serverArguments() {
  std::ifstream opts(dataDir() + "/postmaster.opts");
  std::string line;
  std::getline(opts, line);
  const std::size_t binary = line.find(' ');
  REQUIRE(binary != std::string::npos);
  return line.substr(binary + 1);
}

}  // namespace

TEST_CASE("a PgMedium sees another one's writes through notifications, without a query per call",
          "[postgres]") {
  Replicas replicas;
  PgMedium &writer = replicas.writer, &reader = replicas.reader;

  CHECK_FALSE(reader.changedSince("a", 1));
  const std::uint64_t queries = reader.versionQueries();
  CHECK(queries == 1);
  for (int i = 0; i < 100; ++i) REQUIRE_FALSE(reader.changedSince("a", 1));
  CHECK(reader.versionQueries() == queries);

  const std::vector<MeshPin> pins = vertexPins({0, 1});
  REQUIRE(writer.write("a", 1, pinsDelta(pins)) == Medium::Outcome::Written);
  CHECK(eventually([&] { return reader.changedSince("a", 1); }));
  CHECK(reader.versionQueries() == queries);

  // Read again at version 2: known from the read, no query.
  const auto stored = reader.read("a");
  REQUIRE(stored);
  CHECK(stored->version == 2);
  CHECK(stored->pins == pins);
  CHECK_FALSE(reader.changedSince("a", 2));
  CHECK(reader.versionQueries() == queries);

  REQUIRE(writer.remove("a"));
  CHECK(eventually([&] { return reader.changedSince("a", 2); }));
  CHECK(reader.versionQueries() == queries);
  CHECK_FALSE(reader.read("a"));
}

TEST_CASE("a PgMedium write from a stale version is superseded and writes nothing", "[postgres]") {
  Replicas replicas;
  PgMedium &one = replicas.writer, &other = replicas.reader;

  const std::vector<MeshPin> first = vertexPins({1}), second = vertexPins({2});
  REQUIRE(one.write("a", 1, pinsDelta(first)) == Medium::Outcome::Written);
  SessionDelta stale = pinsDelta(second);
  const Eigen::MatrixX2d pose = replicas.shape.mesh.vertices.array() + 1.0;
  stale.pose = &pose;
  stale.poses["lifted"] = &pose;
  CHECK(other.write("a", 1, stale) == Medium::Outcome::Superseded);
  CHECK(other.write("missing", 1, stale) == Medium::Outcome::Gone);

  const auto stored = other.read("a");
  REQUIRE(stored);
  CHECK(stored->version == 2);
  CHECK(stored->pins == first);
  CHECK(stored->pose.size() == 0);
  CHECK(stored->poses.empty());

  // From the current version the same write is made, all of it.
  REQUIRE(other.write("a", 2, stale) == Medium::Outcome::Written);
  const auto written = one.read("a");
  REQUIRE(written);
  CHECK(written->version == 3);
  CHECK(written->pins == second);
  CHECK(written->pose == pose);
  REQUIRE(written->poses.count("lifted") == 1);
  CHECK(written->poses.at("lifted") == pose);
}

TEST_CASE("of concurrent PgMedium writes from one version exactly one is made", "[postgres]") {
  Replicas replicas;
  PgMedium &one = replicas.writer, &other = replicas.reader;
  std::vector<std::vector<MeshPin>> pins{vertexPins({0}), vertexPins({1}), vertexPins({2}),
                                         vertexPins({3})};
  std::vector<Medium::Outcome> outcomes(pins.size());
  std::vector<std::thread> writers;
  for (std::size_t i = 0; i < pins.size(); ++i)
    writers.emplace_back(
        [&, i] { outcomes[i] = (i % 2 ? one : other).write("a", 1, pinsDelta(pins[i])); });
  for (std::thread& writer : writers) writer.join();
  const auto written = std::count(outcomes.begin(), outcomes.end(), Medium::Outcome::Written);
  CHECK(written == 1);
  CHECK(std::count(outcomes.begin(), outcomes.end(), Medium::Outcome::Superseded) == 3);
  const auto stored = one.read("a");
  REQUIRE(stored);
  CHECK(stored->version == 2);
  const auto winner = std::find(outcomes.begin(), outcomes.end(), Medium::Outcome::Written);
  REQUIRE(winner != outcomes.end());
  CHECK(stored->pins == pins[static_cast<std::size_t>(winner - outcomes.begin())]);
}

TEST_CASE("PostgreSQL connections carry the statement timeout", "[postgres]") {
  ScratchDatabase database;
  pg::ConnectOptions options{serverUrl()};
  options.statementTimeout = 7s;
  pg::Connection connection(options);
  const pg::Result shown = connection.exec("SHOW statement_timeout");
  REQUIRE(shown.rows() == 1);
  CHECK(shown.bytes(0, 0) == "7s");
  try {
    options.statementTimeout = 1s;
    pg::Connection impatient(options);
    impatient.exec("SELECT pg_sleep(30)");
    FAIL("a statement outlived the statement timeout");
  } catch (const StorageError& e) {
    INFO(e.what());
    CHECK(std::string(e.what()).find("statement timeout") != std::string::npos);
    CHECK(e.error != ENOSPC);
  }
}

TEST_CASE("a PgMedium recovers by itself when the database restarts", "[postgres]") {
  if (!std::getenv("DEFORM_TEST_POSTGRES_DATA")) {
    WARN("DEFORM_TEST_POSTGRES_DATA is not set: the database cannot be restarted here");
    return;
  }
  Replicas replicas;
  PgMedium &writer = replicas.writer, &reader = replicas.reader;
  CHECK_FALSE(reader.changedSince("a", 1));

  const std::string arguments = serverArguments();
  pgCtl("-m fast stop");
  CHECK(eventually([&] { return !reader.listening(); }));
  const auto unavailable = [](const std::function<void()>& call) {
    try {
      call();
    } catch (const StorageError& e) {
      INFO(e.what());
      CHECK(std::string(e.what()).find("PostgreSQL") != std::string::npos);
      CHECK(e.error != ENOSPC);
      return true;
    }
    return false;
  };
  CHECK(unavailable([&] { writer.count(); }));
  CHECK(unavailable([&] { writer.read("a"); }));
  const std::vector<MeshPin> pins = vertexPins({2});
  CHECK(unavailable([&] { writer.write("a", 1, pinsDelta(pins)); }));
  CHECK(unavailable([&] { reader.changedSince("a", 1); }));

  pgCtl("-o \"" + arguments + "\" -l '" + dataDir() + "/restart.log' start");
  // Written at once, most likely before the reader's listener is back: its
  // notification is then missed.
  {
    pg::Connection direct = replicas.database.connection();
    direct.run("UPDATE sessions SET version = 2 WHERE id = 'a'");
  }
  CHECK(writer.count() == 1);
  REQUIRE(eventually([&] { return reader.listening(); }));
  CHECK(reader.changedSince("a", 1));
  CHECK(writer.write("a", 2, pinsDelta(pins)) == Medium::Outcome::Written);
  CHECK(eventually([&] { return reader.changedSince("a", 2); }));
}

TEST_CASE("PgMedium expiry removes only idle sessions that are not kept", "[postgres]") {
  ScratchDatabase database;
  Shape shape;
  PgMedium medium(database.options()), other(database.options());
  REQUIRE(eventually([&] { return other.listening(); }));
  medium.insert(shape.session("idle"));
  medium.insert(shape.session("kept", true));
  medium.insert(shape.session("touched"));
  medium.insert(shape.session("fresh"));
  CHECK_FALSE(other.changedSince("idle", 1));
  {
    pg::Connection direct = database.connection();
    direct.run(
        "UPDATE sessions SET used_at = now() - interval '1 hour' "
        "WHERE id IN ('idle', 'kept', 'touched')");
  }
  medium.touch("touched");

  CHECK(medium.expire(60s) == std::vector<std::string>{"idle"});
  CHECK(medium.count() == 3);
  CHECK_FALSE(medium.read("idle"));
  const auto touched = medium.read("touched");
  REQUIRE(touched);
  CHECK(touched->version == 1);
  CHECK(eventually([&] { return other.changedSince("idle", 1); }));
  CHECK(medium.expire(60s).empty());
}

TEST_CASE("a PgMedium lease is exclusive until it runs out, then taken over", "[postgres]") {
  ScratchDatabase database;
  PgMedium one(database.options()), two(database.options());
  REQUIRE(one.lease("expiry", "one", 1s));
  CHECK_FALSE(two.lease("expiry", "two", 60s));
  CHECK(one.lease("expiry", "one", 1s));
  two.release("expiry", "two");
  CHECK_FALSE(two.lease("expiry", "two", 60s));

  const auto start = std::chrono::steady_clock::now();
  CHECK(eventually([&] { return two.lease("expiry", "two", 60s); }));
  CHECK(std::chrono::steady_clock::now() - start > 500ms);
  CHECK_FALSE(one.lease("expiry", "one", 60s));

  two.release("expiry", "two");
  CHECK(one.lease("expiry", "one", 60s));
}

TEST_CASE("PgMedium claims agree on one value and replace only the expected one", "[postgres]") {
  ScratchDatabase database;
  PgMedium one(database.options()), two(database.options());
  CHECK(one.claim("sample", "") == "");
  CHECK(one.claim("sample", "a") == "a");
  CHECK(two.claim("sample", "b") == "a");
  CHECK(two.claim("sample", "b", "stale") == "a");
  CHECK(two.claim("sample", "b", "a") == "b");
  CHECK(one.claim("sample", "") == "b");
}

TEST_CASE("a PgMedium that cannot reach its database says so without the password", "[postgres]") {
  PgOptions options;
  options.url = "postgresql://deform:hunter2secret@127.0.0.1:1/deform";
  options.connectTimeout = 2s;
  try {
    PgMedium medium(options);
    FAIL("a PgMedium was made without a database");
  } catch (const StorageError& e) {
    INFO(e.what());
    CHECK(std::string(e.what()).find("PostgreSQL") != std::string::npos);
    CHECK(std::string(e.what()).find("hunter2secret") == std::string::npos);
    CHECK(e.error == ECONNREFUSED);
  }
}

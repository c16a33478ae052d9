// The Medium contract (server/store/medium.h), checked the same way on both
// mediums: FileMedium on a temporary directory ("[medium][files]") and
// PgMedium on a fresh database of the test server ("[medium][postgres]",
// which needs ctest's "postgres" fixture). Two medium objects on one store
// stand for two replicas.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "pins_test_support.h"
#include "postgres_test_support.h"
#include "server/store/file_medium.h"
#include "server/store/medium.h"
#include "server/store/pg_medium.h"

using namespace deform;
using namespace deform::server;
using namespace std::chrono_literals;
using Outcome = Medium::Outcome;

namespace {

/// A directory of sessions; every medium opened on it shares it.
struct FileBackend {
  /// changedSince reads the directory, so another medium's change shows at once.
  static constexpr bool notifiesLater = false;
  std::filesystem::path dir = std::filesystem::temp_directory_path() /
                              ("deform-medium-test-" + std::to_string(std::random_device()()));
  FileBackend() { std::filesystem::create_directories(dir); }
  ~FileBackend() { std::filesystem::remove_all(dir); }
  std::unique_ptr<Medium> open() { return std::make_unique<FileMedium>(dir); }
};

/// A database of its own, dropped when the test case ends.
struct PgBackend {
  /// Another medium's change arrives as a notification, a little later.
  static constexpr bool notifiesLater = true;
  std::string url = test::freshPostgresDatabase();
  std::unique_ptr<Medium> open() {
    PgOptions options;
    options.url = url;
    return std::make_unique<PgMedium>(options);
  }
};

// Defines the check `name` and runs it as one test case on each medium.
#define MEDIUM_TEST_CASE(name, description)                                         \
  template <class Backend>                                                          \
  void name();                                                                      \
  TEST_CASE("FileMedium: " description, "[medium][files]") { name<FileBackend>(); } \
  TEST_CASE("PgMedium: " description, "[medium][postgres]") { name<PgBackend>(); }  \
  template <class Backend>                                                          \
  void name()

/// How long a notification from another medium may take to arrive.
constexpr auto kNotificationWait = 10s;

/// Whether `condition` holds: at once, or (`later`) within kNotificationWait.
bool holds(const std::function<bool()>& condition, bool later) {
  const auto deadline = std::chrono::steady_clock::now() + kNotificationWait;
  while (!condition()) {
    if (!later || std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(20ms);
  }
  return true;
}

template <class Matrix>
bool sameBits(const Matrix& a, const Matrix& b) {
  // An empty matrix has no data pointer, which memcmp may not be given.
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 ||
          std::memcmp(a.data(), b.data(), sizeof(typename Matrix::Scalar) * a.size()) == 0);
}

/// A 4×3 grid whose coordinates need all 53 bits (a lossy store shows).
Mesh2 testMesh() {
  Mesh2 mesh = makeGrid(4, 3, 0.0, 0.0, 3.0, 2.0);
  mesh.vertices = (mesh.vertices.array() / 3.0 + 0.1).matrix();
  return mesh;
}

/// A picture's bytes as uploaded: every byte value, NUL among them.
std::string testImage() {
  std::string bytes("\x89PNG\r\n\x1a\n", 8);
  for (int i = 0; i < 256; ++i) bytes.push_back(static_cast<char>(i));
  return bytes;
}

/// The rest pose moved by `shift`, with a negative zero.
Eigen::MatrixX2d movedPose(const Mesh2& mesh, double shift) {
  Eigen::MatrixX2d pose = (mesh.vertices.array() + shift).matrix();
  pose(0, 0) = -0.0;
  return pose;
}

/// #V×#H weights, each row summing to 1.
Eigen::MatrixXd testWeights(const Mesh2& mesh, int handles, double seed) {
  Eigen::MatrixXd weights(mesh.vertexCount(), handles);
  for (int v = 0; v < mesh.vertexCount(); ++v) {
    double rest = 1.0;
    for (int h = 0; h + 1 < handles; ++h) {
      weights(v, h) = rest * (seed + v) / (seed + v + 3.0);
      rest -= weights(v, h);
    }
    weights(v, handles - 1) = rest;
  }
  return weights;
}

Handle pointHandle(const Mesh2& mesh, int vertex) {
  Handle handle;
  handle.vertices = {vertex};
  handle.restFrom = handle.restTo = mesh.vertices.row(vertex).transpose();
  return handle;
}

Handle boneHandle() {
  Handle handle;
  handle.type = HandleType::Bone;
  handle.vertices = {5, 6, 7};
  handle.restFrom = {0.1 + 1.0 / 3.0, 0.2};
  handle.restTo = {0.7, 2.0 / 3.0};
  return handle;
}

/// What the test sessions are made of; members stay put, as NewSession and
/// SessionDelta point at them.
struct Sample {
  Mesh2 mesh = testMesh();
  std::string image = testImage();
  std::vector<MeshPin> pins = vertexPins({0, 5, 11});
  Eigen::MatrixX2d pose = movedPose(mesh, 0.25);
  std::vector<Handle> handles{pointHandle(mesh, 0), boneHandle()};
  StoredWeights weights{testWeights(mesh, 2, 0.5), {1.25e-9, 17, false, 12.345}};
  Eigen::MatrixX2d walk = movedPose(mesh, -1.0 / 7.0);
  Eigen::MatrixX2d jump = movedPose(mesh, 2.0 / 9.0);

  SessionSummary summary(const std::string& id) const {
    return {id, "Bärchen \"quoted\" ✓ " + id, mesh.vertexCount(), mesh.triangleCount(), 1};
  }
  NewSession session(const SessionSummary& summary, bool keep = false,
                     bool withImage = true) const {
    NewSession session;
    session.summary = summary;
    session.mesh = &mesh;
    if (withImage) session.image = image;
    session.keep = keep;
    return session;
  }
  /// Every part at once.
  SessionDelta everything() const {
    SessionDelta delta;
    delta.pins = &pins;
    delta.pose = &pose;
    delta.poseFromDeform = true;
    delta.handles = &handles;
    delta.weights = &weights;
    delta.poses = {{"walk", &walk}, {"jump", &jump}};
    return delta;
  }
};

void checkSummary(const SessionSummary& actual, const SessionSummary& expected) {
  CHECK(actual.id == expected.id);
  CHECK(actual.name == expected.name);
  CHECK(actual.vertexCount == expected.vertexCount);
  CHECK(actual.triangleCount == expected.triangleCount);
  CHECK(actual.components == expected.components);
}

void checkHandles(const std::vector<Handle>& actual, const std::vector<Handle>& expected) {
  REQUIRE(actual.size() == expected.size());
  for (std::size_t i = 0; i < actual.size(); ++i) {
    CHECK(actual[i].type == expected[i].type);
    CHECK(actual[i].vertices == expected[i].vertices);
    CHECK(actual[i].restFrom == expected[i].restFrom);
    CHECK(actual[i].restTo == expected[i].restTo);
  }
}

void checkWeights(const std::optional<StoredWeights>& actual, const StoredWeights* expected) {
  REQUIRE(actual.has_value() == (expected != nullptr));
  if (!expected) return;
  CHECK(sameBits(actual->weights, expected->weights));
  CHECK(actual->report.kktResidual == expected->report.kktResidual);
  CHECK(actual->report.iterations == expected->report.iterations);
  CHECK(actual->report.converged == expected->report.converged);
  CHECK(actual->report.milliseconds == expected->report.milliseconds);
}

void checkPoses(const std::map<std::string, Eigen::MatrixX2d>& actual,
                const std::map<std::string, const Eigen::MatrixX2d*>& expected) {
  std::set<std::string> actualNames, expectedNames;
  for (const auto& [name, pose] : actual) actualNames.insert(name);
  for (const auto& [name, pose] : expected) expectedNames.insert(name);
  REQUIRE(actualNames == expectedNames);
  for (const auto& [name, pose] : expected) {
    INFO("stored pose " << name);
    CHECK(sameBits(actual.at(name), *pose));
  }
}

std::map<std::string, const Eigen::MatrixX2d*> posePointers(
    const std::map<std::string, Eigen::MatrixX2d>& poses) {
  std::map<std::string, const Eigen::MatrixX2d*> pointers;
  for (const auto& [name, pose] : poses) pointers[name] = &pose;
  return pointers;
}

/// The parts a write may change.
enum Part : unsigned { kPins = 1, kPose = 2, kHandles = 4, kWeights = 8, kPoses = 16 };

/// `actual` equals `expected` but for the parts in `except` (and the version).
void checkSameParts(const StoredSession& actual, const StoredSession& expected,
                    unsigned except = 0) {
  CHECK(actual.damage.empty());
  checkSummary(actual.summary, expected.summary);
  CHECK(sameBits(actual.mesh.vertices, expected.mesh.vertices));
  CHECK(sameBits(actual.mesh.triangles, expected.mesh.triangles));
  CHECK(actual.image == expected.image);
  CHECK(actual.keep == expected.keep);
  if (!(except & kPins)) CHECK(actual.pins == expected.pins);
  if (!(except & kPose)) {
    CHECK(sameBits(actual.pose, expected.pose));
    CHECK(actual.poseFromDeform == expected.poseFromDeform);
  }
  if (!(except & kHandles)) checkHandles(actual.handles, expected.handles);
  if (!(except & kWeights)) {
    checkWeights(actual.weights, expected.weights ? &*expected.weights : nullptr);
  }
  if (!(except & kPoses)) checkPoses(actual.poses, posePointers(expected.poses));
}

StoredSession mustRead(Medium& medium, const std::string& id) {
  std::optional<StoredSession> session = medium.read(id);
  REQUIRE(session.has_value());
  return std::move(*session);
}

/// Runs `work(i)` on `count` threads at once; the first exception's message
/// (Catch's assertions are for the main thread).
std::string runThreads(int count, const std::function<void(int)>& work) {
  std::mutex mutex;
  std::string failure;
  std::vector<std::thread> threads;
  for (int i = 0; i < count; ++i) {
    threads.emplace_back([&, i] {
      try {
        work(i);
      } catch (const std::exception& error) {
        std::lock_guard lock(mutex);
        if (failure.empty()) failure = error.what();
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  return failure;
}

}  // namespace

MEDIUM_TEST_CASE(insertedSessionReadsBack, "an inserted session reads back exactly, at version 1") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  const SessionSummary pictured = sample.summary("pictured"), plain = sample.summary("plain");
  medium->insert(sample.session(pictured, true));
  medium->insert(sample.session(plain, false, false));

  const StoredSession session = mustRead(*medium, "pictured");
  CHECK(session.version == 1);
  checkSummary(session.summary, pictured);
  CHECK(sameBits(session.mesh.vertices, sample.mesh.vertices));
  CHECK(sameBits(session.mesh.triangles, sample.mesh.triangles));
  CHECK(session.image == sample.image);
  CHECK(session.keep);
  CHECK(session.pins.empty());
  CHECK(session.pose.size() == 0);
  CHECK_FALSE(session.poseFromDeform);
  CHECK(session.handles.empty());
  CHECK_FALSE(session.weights.has_value());
  CHECK(session.poses.empty());
  CHECK(session.damage.empty());

  const StoredSession other = mustRead(*backend.open(), "plain");
  CHECK(other.version == 1);
  checkSummary(other.summary, plain);
  CHECK(other.image.empty());
  CHECK_FALSE(other.keep);
  CHECK(sameBits(other.mesh.vertices, sample.mesh.vertices));

  CHECK_FALSE(medium->read("never-stored").has_value());
  CHECK(medium->count() == 2);
}

MEDIUM_TEST_CASE(eachPartAlone, "each part is written alone and the others stay as they were") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  medium->insert(sample.session(sample.summary("parts")));
  REQUIRE(medium->write("parts", 1, sample.everything()) == Outcome::Written);
  const StoredSession before = mustRead(*medium, "parts");
  REQUIRE(before.version == 2);
  CHECK(before.pins == sample.pins);
  CHECK(sameBits(before.pose, sample.pose));
  CHECK(before.poseFromDeform);
  checkHandles(before.handles, sample.handles);
  checkWeights(before.weights, &sample.weights);
  checkPoses(before.poses, {{"walk", &sample.walk}, {"jump", &sample.jump}});

  const auto writeAndRead = [&](const SessionDelta& delta, std::uint64_t version) {
    REQUIRE(medium->write("parts", version, delta) == Outcome::Written);
    StoredSession after = mustRead(*medium, "parts");
    CHECK(after.version == version + 1);
    return after;
  };

  SECTION("pins") {
    const std::vector<MeshPin> pins = vertexPins({3, 4});
    SessionDelta delta;
    delta.pins = &pins;
    const StoredSession after = writeAndRead(delta, 2);
    CHECK(after.pins == pins);
    checkSameParts(after, before, kPins);
  }
  SECTION("the pose and whether a deform made it") {
    const Eigen::MatrixX2d pose = movedPose(sample.mesh, 1e-300);
    SessionDelta delta;
    delta.pose = &pose;
    delta.poseFromDeform = false;
    const StoredSession after = writeAndRead(delta, 2);
    CHECK(sameBits(after.pose, pose));
    CHECK_FALSE(after.poseFromDeform);
    checkSameParts(after, before, kPose);
  }
  SECTION("handles with their weights") {
    const std::vector<Handle> handles{pointHandle(sample.mesh, 3)};
    const StoredWeights weights{testWeights(sample.mesh, 1, 0.0), {0.0, 0, true, 0.5}};
    SessionDelta delta;
    delta.handles = &handles;
    delta.weights = &weights;
    const StoredSession after = writeAndRead(delta, 2);
    checkHandles(after.handles, handles);
    checkWeights(after.weights, &weights);
    checkSameParts(after, before, kHandles | kWeights);
  }
  SECTION("handles without weights drop the stored weights") {
    const std::vector<Handle> handles{boneHandle(), pointHandle(sample.mesh, 11)};
    SessionDelta delta;
    delta.handles = &handles;
    const StoredSession after = writeAndRead(delta, 2);
    checkHandles(after.handles, handles);
    CHECK_FALSE(after.weights.has_value());
    checkSameParts(after, before, kHandles | kWeights);
  }
  SECTION("the weights only, then none") {
    const StoredWeights weights{testWeights(sample.mesh, 2, 4.0), {3e-7, 250, true, 99.5}};
    SessionDelta delta;
    delta.weightsOnly = true;
    delta.weights = &weights;
    const StoredSession after = writeAndRead(delta, 2);
    checkWeights(after.weights, &weights);
    checkSameParts(after, before, kWeights);

    delta.weights = nullptr;
    const StoredSession dropped = writeAndRead(delta, 3);
    CHECK_FALSE(dropped.weights.has_value());
    checkSameParts(dropped, before, kWeights);
  }
  SECTION("stored poses added, replaced and removed") {
    const Eigen::MatrixX2d run = movedPose(sample.mesh, 5.5), walk = movedPose(sample.mesh, -3.0);
    SessionDelta delta;
    delta.poses = {{"run", &run}, {"walk", &walk}, {"jump", nullptr}};
    const StoredSession after = writeAndRead(delta, 2);
    checkPoses(after.poses, {{"run", &run}, {"walk", &walk}});
    checkSameParts(after, before, kPoses);
  }
}

MEDIUM_TEST_CASE(versionCounts, "every write makes the version one more, and touch none") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  medium->insert(sample.session(sample.summary("counted")));
  for (int pin = 0; pin < 5; ++pin) {
    const std::vector<MeshPin> pins{MeshPin::atVertex(pin)};
    SessionDelta delta;
    delta.pins = &pins;
    REQUIRE(medium->write("counted", 1 + pin, delta) == Outcome::Written);
    const StoredSession session = mustRead(*medium, "counted");
    CHECK(session.version == static_cast<std::uint64_t>(2 + pin));
    CHECK(session.pins == pins);
  }
  medium->touch("counted");
  CHECK(mustRead(*medium, "counted").version == 6);
}

MEDIUM_TEST_CASE(staleWrite, "a write from a stale version is superseded and changes nothing") {
  Backend backend;
  const auto first = backend.open();
  const auto second = backend.open();
  const Sample sample;
  first->insert(sample.session(sample.summary("contested")));
  REQUIRE(second->read("contested").has_value());

  SessionDelta pins;
  pins.pins = &sample.pins;
  REQUIRE(second->write("contested", 1, pins) == Outcome::Written);
  const StoredSession written = mustRead(*first, "contested");

  SessionDelta stale = sample.everything();
  CHECK(first->write("contested", 1, stale) == Outcome::Superseded);
  CHECK(second->write("contested", 1, stale) == Outcome::Superseded);
  CHECK(first->write("contested", 3, stale) == Outcome::Superseded);
  const StoredSession after = mustRead(*first, "contested");
  CHECK(after.version == 2);
  CHECK(after.pins == sample.pins);
  checkSameParts(after, written);
}

MEDIUM_TEST_CASE(removal, "a removed session reads as none, takes no write, and is removed once") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  medium->insert(sample.session(sample.summary("doomed")));
  medium->insert(sample.session(sample.summary("spared")));
  CHECK(medium->remove("doomed"));
  CHECK_FALSE(medium->read("doomed").has_value());
  CHECK_FALSE(backend.open()->read("doomed").has_value());
  CHECK_FALSE(medium->remove("doomed"));
  CHECK_FALSE(medium->remove("never-stored"));

  SessionDelta delta = sample.everything();
  CHECK(medium->write("doomed", 1, delta) == Outcome::Gone);
  CHECK(medium->write("never-stored", 1, delta) == Outcome::Gone);
  CHECK_FALSE(medium->read("doomed").has_value());
  CHECK(medium->count() == 1);
  CHECK(mustRead(*medium, "spared").version == 1);
}

MEDIUM_TEST_CASE(changedSince, "changedSince tells of another medium's writes and removal") {
  Backend backend;
  const auto writer = backend.open();
  const auto other = backend.open();
  const Sample sample;
  writer->insert(sample.session(sample.summary("watched")));
  CHECK_FALSE(writer->changedSince("watched", 1));
  REQUIRE(mustRead(*other, "watched").version == 1);
  CHECK_FALSE(other->changedSince("watched", 1));

  SessionDelta delta;
  delta.pins = &sample.pins;
  REQUIRE(writer->write("watched", 1, delta) == Outcome::Written);
  CHECK_FALSE(writer->changedSince("watched", 2));
  CHECK(holds([&] { return writer->changedSince("watched", 1); }, Backend::notifiesLater));
  CHECK(holds([&] { return other->changedSince("watched", 1); }, Backend::notifiesLater));
  CHECK_FALSE(other->changedSince("watched", 2));

  REQUIRE(other->write("watched", 2, delta) == Outcome::Written);
  CHECK_FALSE(other->changedSince("watched", 3));
  CHECK(holds([&] { return writer->changedSince("watched", 2); }, Backend::notifiesLater));

  REQUIRE(other->remove("watched"));
  CHECK(holds([&] { return writer->changedSince("watched", 3); }, Backend::notifiesLater));
  CHECK(other->changedSince("watched", 3));
}

MEDIUM_TEST_CASE(concurrentWriters,
                 "concurrent writers on two mediums never lose a written change") {
  Backend backend;
  const std::vector<std::shared_ptr<Medium>> media{backend.open(), backend.open()};
  const Sample sample;
  media[0]->insert(sample.session(sample.summary("busy")));
  constexpr int kThreads = 4, kWritesEach = 5, kAttemptsEach = 400;

  std::mutex mutex;
  std::set<std::string> written;
  const std::string failure = runThreads(kThreads, [&](int thread) {
    Medium& medium = *media[thread % 2];
    const Eigen::MatrixX2d pose = movedPose(sample.mesh, thread);
    int mine = 0;
    for (int attempt = 0; attempt < kAttemptsEach && mine < kWritesEach; ++attempt) {
      const std::optional<StoredSession> session = medium.read("busy");
      if (!session) throw std::runtime_error("the session vanished");
      const std::string name = "t" + std::to_string(thread) + "-" + std::to_string(attempt);
      SessionDelta delta;
      delta.poses = {{name, &pose}};
      const Outcome outcome = medium.write("busy", session->version, delta);
      if (outcome == Outcome::Gone) throw std::runtime_error("the write found no session");
      if (outcome == Outcome::Written) {
        ++mine;
        std::lock_guard lock(mutex);
        written.insert(name);
      }
    }
  });
  REQUIRE(failure.empty());

  CHECK(written.size() == static_cast<std::size_t>(kThreads * kWritesEach));
  const StoredSession session = mustRead(*media[1], "busy");
  std::set<std::string> stored;
  for (const auto& [name, pose] : session.poses) stored.insert(name);
  CHECK(stored == written);
  CHECK(session.version == 1 + written.size());
}

MEDIUM_TEST_CASE(listing, "the listing pages through every session once, in id order") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  CHECK(medium->count() == 0);
  CHECK(medium->list(7, "").sessions.empty());

  std::vector<std::string> ids;
  for (int i = 0; i < 25; ++i) ids.push_back((i < 10 ? "shape-0" : "shape-") + std::to_string(i));
  std::vector<std::string> shuffled = ids;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937(7));
  for (const std::string& id : shuffled) medium->insert(sample.session(sample.summary(id)));
  CHECK(medium->count() == 25);

  std::vector<std::string> listed;
  std::vector<std::size_t> sizes;
  std::string after;
  do {
    const SummaryPage page = medium->list(7, after);
    sizes.push_back(page.sessions.size());
    for (const SessionSummary& summary : page.sessions) {
      listed.push_back(summary.id);
      checkSummary(summary, sample.summary(summary.id));
    }
    after = page.next;
  } while (!after.empty() && sizes.size() < 10);
  CHECK(sizes == std::vector<std::size_t>{7, 7, 7, 4});
  CHECK(listed == ids);

  const SummaryPage between = medium->list(2, "shape-10x");
  REQUIRE(between.sessions.size() == 2);
  CHECK(between.sessions[0].id == "shape-11");
  CHECK(between.sessions[1].id == "shape-12");
  const SummaryPage all = medium->list(100, "");
  CHECK(all.sessions.size() == 25);
  CHECK(all.next.empty());
  CHECK(medium->list(5, "shape-24").sessions.empty());

  REQUIRE(medium->remove("shape-03"));
  CHECK(medium->count() == 24);
  CHECK(backend.open()->count() == 24);
  const SummaryPage first = medium->list(4, "");
  REQUIRE(first.sessions.size() == 4);
  CHECK(first.sessions[3].id == "shape-04");
}

MEDIUM_TEST_CASE(expiry, "expiry removes only the unkept sessions idle longer than the window") {
  Backend backend;
  const auto medium = backend.open();
  const Sample sample;
  for (const char* id : {"idle", "touched", "written"}) {
    medium->insert(sample.session(sample.summary(id)));
  }
  medium->insert(sample.session(sample.summary("kept"), true));
  constexpr auto kWindow = 2s;
  CHECK(medium->expire(kWindow).empty());

  std::this_thread::sleep_for(kWindow + 1s);
  medium->touch("touched");
  SessionDelta delta;
  delta.pins = &sample.pins;
  REQUIRE(medium->write("written", 1, delta) == Outcome::Written);
  CHECK(backend.open()->expire(kWindow) == std::vector<std::string>{"idle"});

  CHECK_FALSE(medium->read("idle").has_value());
  CHECK(mustRead(*medium, "touched").version == 1);
  CHECK(mustRead(*medium, "written").version == 2);
  CHECK(mustRead(*medium, "kept").keep);
  CHECK(medium->count() == 3);
  CHECK(medium->expire(kWindow).empty());
}

MEDIUM_TEST_CASE(claim, "a claim keeps the first value, and concurrent claims agree") {
  Backend backend;
  const std::vector<std::shared_ptr<Medium>> media{backend.open(), backend.open()};
  CHECK(media[0]->claim("key", "first") == "first");
  CHECK(media[0]->claim("key", "second") == "first");
  CHECK(media[1]->claim("key", "third") == "first");
  CHECK(media[1]->claim("other key", "its own") == "its own");

  constexpr int kThreads = 8;
  std::vector<std::string> results(kThreads);
  const std::string failure = runThreads(kThreads, [&](int thread) {
    results[thread] = media[thread % 2]->claim("race", "value " + std::to_string(thread));
  });
  REQUIRE(failure.empty());
  const std::string winner = results[0];
  CHECK(winner.rfind("value ", 0) == 0);
  for (const std::string& result : results) CHECK(result == winner);
  CHECK(media[0]->claim("race", "late") == winner);

  // A stale value is replaced by the one claim that names it, once.
  const std::string failed = runThreads(kThreads, [&](int thread) {
    results[thread] = media[thread % 2]->claim("race", "next " + std::to_string(thread), winner);
  });
  REQUIRE(failed.empty());
  const std::string successor = results[0];
  CHECK(successor.rfind("next ", 0) == 0);
  for (const std::string& result : results) CHECK(result == successor);
}

MEDIUM_TEST_CASE(claimReplace, "a claim replaces only the value it expects; an empty one reads") {
  Backend backend;
  const std::vector<std::shared_ptr<Medium>> media{backend.open(), backend.open()};
  CHECK(media[0]->claim("key", "").empty());
  CHECK(media[1]->claim("key", "first") == "first");
  CHECK(media[0]->claim("key", "") == "first");
  CHECK(media[0]->claim("key", "second", "not stored") == "first");
  CHECK(media[0]->claim("key", "second", "first") == "second");
  CHECK(media[1]->claim("key", "third", "first") == "second");
  CHECK(media[1]->claim("key", "") == "second");
  CHECK(media[1]->claim("new key", "its own", "anything") == "its own");
}

MEDIUM_TEST_CASE(lease,
                 "a lease is its owner's until it runs out, renewed, released or taken over") {
  Backend backend;
  const auto mine = backend.open();
  const auto theirs = backend.open();
  using Clock = std::chrono::steady_clock;
  constexpr auto kTtl = 4s;

  const auto taken = Clock::now();
  REQUIRE(mine->lease("job", "me", kTtl));
  CHECK_FALSE(theirs->lease("job", "them", kTtl));
  CHECK_FALSE(mine->lease("job", "them", kTtl));
  CHECK(theirs->lease("another job", "them", kTtl));

  // Released by its owner only.
  theirs->release("job", "them");
  CHECK_FALSE(theirs->lease("job", "them", kTtl));
  mine->release("job", "me");
  CHECK(theirs->lease("job", "them", kTtl));
  CHECK_FALSE(mine->lease("job", "me", kTtl));
  theirs->release("job", "them");
  REQUIRE(mine->lease("job", "me", kTtl));

  // Renewed: still held after the first term would have run out.
  std::this_thread::sleep_until(taken + 2500ms);
  const auto renewed = Clock::now();
  REQUIRE(mine->lease("job", "me", kTtl));
  std::this_thread::sleep_until(taken + kTtl + 1250ms);
  if (Clock::now() < renewed + kTtl - 500ms) {
    CHECK_FALSE(theirs->lease("job", "them", kTtl));
  } else {
    WARN("the machine was too slow to check the renewal within its term");
  }

  // Taken over once it ran out.
  std::this_thread::sleep_until(renewed + kTtl + 1s);
  CHECK(theirs->lease("job", "them", kTtl));
  CHECK_FALSE(mine->lease("job", "me", kTtl));
}

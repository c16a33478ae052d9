// The store's parts apart: the session table in front of a medium that
// records every write, the flusher, idle expiry and the memory budget.
#include <catch2/catch.hpp>
#include <cerrno>
#include <functional>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>
#include <utility>

#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "pins_test_support.h"
#include "proto/errors.h"
#include "server/session_errors.h"
#include "server/session_store.h"
#include "server/store/expiry.h"
#include "server/store/flusher.h"
#include "server/store/memory_budget.h"

using namespace deform;
using namespace deform::server;

namespace {

/// A medium in a map that records what every write changed, and can be
/// told that another replica wrote a session or that it is down.
class RecordingMedium final : public Medium {
 public:
  struct Write {
    std::string id;
    bool pins = false, pose = false, handles = false, weights = false;
    std::size_t poses = 0;
  };

  std::mutex mutex;
  std::map<std::string, StoredSession> sessions;
  std::vector<Write> writes;
  std::set<std::string> changedElsewhere;
  bool down = false;

  std::vector<Write> writesOf(const std::string& id) {
    std::lock_guard lock(mutex);
    std::vector<Write> of;
    for (const Write& w : writes)
      if (w.id == id) of.push_back(w);
    return of;
  }

  void insert(const NewSession& s) override {
    std::lock_guard lock(mutex);
    check();
    StoredSession stored;
    stored.version = 1;
    stored.summary = s.summary;
    stored.mesh = *s.mesh;
    stored.image = std::string(s.image);
    stored.keep = s.keep;
    sessions[s.summary.id] = stored;
  }
  std::optional<StoredSession> read(const std::string& id) override {
    std::optional<StoredSession> stored;
    {
      std::lock_guard lock(mutex);
      check();
      changedElsewhere.erase(id);
      if (const auto it = sessions.find(id); it != sessions.end()) stored = it->second;
    }
    if (const std::function<void()> hook = std::exchange(afterRead, nullptr)) hook();
    return stored;
  }
  /// Runs once, after the next read, before it returns.
  std::function<void()> afterRead;
  Outcome write(const std::string& id, std::uint64_t version, const SessionDelta& d) override {
    std::lock_guard lock(mutex);
    check();
    const auto it = sessions.find(id);
    if (it == sessions.end()) return Outcome::Gone;
    StoredSession& s = it->second;
    if (s.version != version) return Outcome::Superseded;
    if (d.pins) s.pins = *d.pins;
    if (d.pose) s.pose = *d.pose, s.poseFromDeform = d.poseFromDeform;
    if (d.handles) s.handles = *d.handles;
    if (d.handles || d.weightsOnly) {
      s.weights.reset();
      if (d.weights) s.weights = *d.weights;
    }
    for (const auto& [name, pose] : d.poses)
      if (pose)
        s.poses[name] = *pose;
      else
        s.poses.erase(name);
    ++s.version;
    writes.push_back({id, d.pins != nullptr, d.pose != nullptr, d.handles != nullptr,
                      d.handles || d.weightsOnly, d.poses.size()});
    return Outcome::Written;
  }
  bool remove(const std::string& id) override {
    std::lock_guard lock(mutex);
    check();
    return sessions.erase(id) > 0;
  }
  bool changedSince(const std::string& id, std::uint64_t version) override {
    std::lock_guard lock(mutex);
    check();
    const auto it = sessions.find(id);
    return it == sessions.end() || it->second.version != version || changedElsewhere.count(id);
  }
  void touch(const std::string&) override {}
  std::vector<std::string> expire(std::chrono::seconds) override { return expired; }
  SummaryPage list(std::size_t, const std::string&) override { return {}; }
  std::size_t count() override { return sessions.size(); }
  std::string claim(const std::string&, const std::string& value, const std::string&) override {
    return value;
  }
  bool lease(const std::string&, const std::string&, std::chrono::seconds) override {
    return true;
  }
  void release(const std::string&, const std::string&) override {}

  /// What expire reports, as if the medium had removed them.
  std::vector<std::string> expired;

 private:
  void check() const {
    if (down) throw StorageError("the test's medium is down", EIO);
  }
};

Mesh2 bar() { return makeBar(3); }

}  // namespace

TEST_CASE("Only the parts that changed are written, and only once", "[store]") {
  auto owned = std::make_unique<RecordingMedium>();
  RecordingMedium& medium = *owned;
  Store store(std::move(owned));
  Mesh2 mesh = bar();
  const auto session = store.create("s", mesh, validateMesh(mesh));
  const std::string id = session->id();
  CHECK(medium.sessions.at(id).version == 1);
  CHECK(store.save(*session));
  CHECK(medium.writesOf(id).empty());  // nothing changed since it was created

  session->setPins(vertexPins({0, 26}));
  REQUIRE(store.save(*session));
  REQUIRE(medium.writesOf(id).size() == 1);
  CHECK(medium.writesOf(id)[0].pins);
  CHECK_FALSE(medium.writesOf(id)[0].pose);
  CHECK_FALSE(medium.writesOf(id)[0].handles);

  Eigen::MatrixX2d targets(2, 2);
  targets << 0, 0, 5, 2;
  session->deform(targets, {});
  session->deform(targets * 1.1, {});
  REQUIRE(store.save(*session));
  REQUIRE(store.save(*session));  // twice: written once
  const auto writes = medium.writesOf(id);
  REQUIRE(writes.size() == 2);
  CHECK(writes[1].pose);  // a drag writes the pose alone
  CHECK_FALSE(writes[1].pins);
  CHECK_FALSE(writes[1].handles);
  CHECK(writes[1].poses == 0);
  CHECK(medium.sessions.at(id).version == 3);
  CHECK(medium.sessions.at(id).pose == *session->state().pose);
  CHECK(medium.sessions.at(id).poseFromDeform);

  session->storePose("a", session->state().pose);
  REQUIRE(store.save(*session));
  CHECK(medium.writesOf(id).back().poses == 1);
  CHECK_FALSE(medium.writesOf(id).back().pose);
  session->removePose("a");
  REQUIRE(store.save(*session));
  CHECK(medium.writesOf(id).back().poses == 1);
  CHECK(medium.sessions.at(id).poses.empty());
}

TEST_CASE("A copy another replica changed is read again, and a stale one never written",
          "[store]") {
  auto owned = std::make_unique<RecordingMedium>();
  RecordingMedium& medium = *owned;
  Store store(std::move(owned));
  Mesh2 mesh = bar();
  const auto session = store.create("s", mesh, validateMesh(mesh));
  const std::string id = session->id();
  session->setPins(vertexPins({0, 26}));
  REQUIRE(store.save(*session));
  CHECK(store.find(id) == session);  // unchanged: the same copy, factorization and all

  // Another replica stores other pins.
  medium.sessions.at(id).pins = vertexPins({1, 25});
  ++medium.sessions.at(id).version;
  const auto fresh = store.find(id);
  REQUIRE(fresh);
  CHECK(fresh != session);
  CHECK(fresh->state().pins == vertexPins({1, 25}));
  CHECK_FALSE(fresh->hasPrecomputed());  // the stale factorization is gone with its copy
  CHECK_FALSE(store.holds(session));
  CHECK_FALSE(store.save(*session));  // the stale copy is never written

  // A race between the lookup and the write: the write is refused.
  fresh->setPins(vertexPins({2, 24}));
  ++medium.sessions.at(id).version;
  CHECK_FALSE(store.save(*fresh));
  CHECK(medium.sessions.at(id).pins == vertexPins({1, 25}));
  CHECK_FALSE(store.holds(fresh));
  const auto third = store.find(id);
  REQUIRE(third);
  CHECK(third->state().pins == vertexPins({1, 25}));
}

TEST_CASE("A session removed while a lookup read it is not brought back", "[store]") {
  auto owned = std::make_unique<RecordingMedium>();
  RecordingMedium& medium = *owned;
  Store store(std::move(owned));
  Mesh2 mesh = bar();
  const std::string id = store.create("s", mesh, validateMesh(mesh))->id();
  medium.changedElsewhere.insert(id);  // the held copy is stale: the next lookup reads it
  medium.afterRead = [&] { CHECK(store.remove(id)); };  // between the read and its result
  CHECK_FALSE(store.find(id));
  CHECK(store.size() == 0);
  CHECK_FALSE(medium.sessions.count(id));
  CHECK_FALSE(store.find(id));
}

TEST_CASE("A medium that is down fails lookups and writes with a storage error", "[store]") {
  auto owned = std::make_unique<RecordingMedium>();
  RecordingMedium& medium = *owned;
  Store store(std::move(owned));
  Mesh2 mesh = bar();
  const auto session = store.create("s", mesh, validateMesh(mesh));
  session->setPins(vertexPins({0, 26}));
  medium.down = true;
  CHECK_THROWS_AS(store.find(session->id()), StorageFailure);
  CHECK_THROWS_AS(store.save(*session), StorageError);
  try {
    store.create("t", mesh, validateMesh(mesh));
    FAIL("created while the medium was down");
  } catch (const StorageFailure& e) {
    CHECK(e.kind() == StorageFailure::Kind::Unavailable);
  }
  CHECK(store.size() == 1);
  medium.down = false;  // back: the change is stored by the next save
  CHECK(store.find(session->id()) == session);
  CHECK(store.save(*session));
  CHECK(medium.sessions.at(session->id()).pins == vertexPins({0, 26}));
}

TEST_CASE("The flusher stores the sessions that changed, and only those", "[store]") {
  auto owned = std::make_unique<RecordingMedium>();
  RecordingMedium& medium = *owned;
  Store store(std::move(owned));
  Mesh2 mesh = bar();
  const auto dragged = store.create("dragged", mesh, validateMesh(mesh));
  const auto still = store.create("still", mesh, validateMesh(mesh));
  dragged->setPins(vertexPins({0, 26}));
  Flusher flusher(store, std::chrono::milliseconds(20));
  Eigen::MatrixX2d targets(2, 2);
  targets << 0, 0, 5, 2;
  dragged->deform(targets, {});
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (medium.writesOf(dragged->id()).empty() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // Many more rounds: nothing changed, nothing is written.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  REQUIRE(medium.writesOf(dragged->id()).size() == 1);
  CHECK(medium.writesOf(dragged->id())[0].pins);
  CHECK(medium.writesOf(dragged->id())[0].pose);
  CHECK(medium.writesOf(still->id()).empty());
}

TEST_CASE("Idle expiry removes what the medium expired, and in memory spares kept sessions",
          "[store]") {
  {
    auto owned = std::make_unique<RecordingMedium>();
    RecordingMedium& medium = *owned;
    Store store(std::move(owned), std::chrono::seconds(1));
    Mesh2 mesh = bar();
    const auto gone = store.create("gone", mesh, validateMesh(mesh));
    const auto kept = store.create("kept", mesh, validateMesh(mesh), nullptr, {}, true);
    CHECK(medium.sessions.at(kept->id()).keep);
    medium.expired = {gone->id()};
    medium.sessions.erase(gone->id());
    IdleExpiry expiry(std::chrono::seconds(1));
    CHECK(expiry.expire(store) == 1);
    CHECK_FALSE(store.holds(gone));
    CHECK(store.holds(kept));
    CHECK(expiry.expirations() == 1);
  }
  Store store(nullptr, std::chrono::seconds(1));
  Mesh2 mesh = bar();
  const auto kept = store.create("kept", mesh, validateMesh(mesh), nullptr, {}, true);
  const auto idle = store.create("idle", mesh, validateMesh(mesh));
  IdleExpiry expiry(std::chrono::seconds(1));
  CHECK(expiry.expire(store) == 0);  // all used just now
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  const auto fresh = store.create("fresh", mesh, validateMesh(mesh));  // used within the expiry
  CHECK(expiry.expire(store) == 1);
  CHECK_FALSE(store.find(idle->id()));
  CHECK(store.find(kept->id()));
  CHECK(store.find(fresh->id()));
  CHECK(IdleExpiry(std::chrono::seconds(0)).expire(store) == 0);  // no expiry: never
}

TEST_CASE("Over the memory budget, all but the most recently used session lose their "
          "precomputations",
          "[store]") {
  Store store(nullptr);
  std::vector<std::shared_ptr<Session>> sessions;
  for (const char* name : {"a", "b", "c"}) {
    Mesh2 mesh = bar();
    sessions.push_back(store.create(name, mesh, validateMesh(mesh)));
    sessions.back()->setPins(vertexPins({0, 26}));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  sessions[0]->touch();  // now the most recently used
  std::size_t resident = 100;
  MemoryBudget within(200, [&] { return resident; });
  CHECK(within.trim(store) == 0);
  MemoryBudget over(50, [&] { return resident; });  // never gets under
  CHECK(over.trim(store) == 2);
  CHECK(sessions[0]->hasPrecomputed());
  CHECK_FALSE(sessions[1]->hasPrecomputed());
  CHECK_FALSE(sessions[2]->hasPrecomputed());
  CHECK(over.evictions() == 2);
  CHECK(over.trim(store) == 0);  // nothing left to drop
}

TEST_CASE("Session and store errors get their statuses from the one error table", "[store]") {
  const auto reply = [](const auto& e, int status, const std::string& code) {
    const proto::ErrorReply r = proto::describeError(std::make_exception_ptr(e));
    CHECK(r.status == status);
    CHECK(r.body["error"]["code"] == code);
    CHECK(r.body["error"]["message"] == e.what());
    return r;
  };
  using Kind = SessionConflict::Kind;
  reply(SessionConflict(Kind::PinsNotSet, "no pins"), 409, "pins_not_set");
  reply(SessionConflict(Kind::HandlesNotSet, "no handles"), 409, "handles_not_set");
  reply(SessionConflict(Kind::WeightsPending, "pending"), 409, "weights_pending");
  reply(SessionConflict(Kind::Superseded, "newer"), 409, "superseded");
  const auto poses = reply(SessionConflict(Kind::TooManyPoses, "full", "/name"), 409,
                           "too_many_poses");
  CHECK(poses.body["error"]["field"] == "/name");
  reply(StorageFailure(StorageFailure::Kind::DiskFull, "full"), 507, "insufficient_storage");
  reply(StorageFailure(StorageFailure::Kind::Unavailable, "io"), 503, "storage_unavailable");
  CHECK(storageFailureOf(StorageError("x", ENOSPC)).kind() == StorageFailure::Kind::DiskFull);
  CHECK(storageFailureOf(StorageError("x", EIO)).kind() == StorageFailure::Kind::Unavailable);

  Mesh2 mesh = makeBar(3);
  MeshReport report = validateMesh(mesh);
  Session session("s", "s", std::move(mesh), std::move(report));
  const auto full = std::make_shared<const Eigen::MatrixX2d>(session.mesh().vertices);
  for (std::size_t i = 0; i < Session::kMaxPoses; ++i) session.storePose(std::to_string(i), full);
  try {
    session.storePose("one more", full);
    FAIL("a pose past the most a session keeps was stored");
  } catch (const SessionConflict& e) {
    CHECK(e.kind() == Kind::TooManyPoses);
    CHECK(e.field == std::optional<std::string>("/name"));
  }
}

// The store's parts apart: the flusher, idle expiry and the memory budget,
// on a store of their own (which also shows what a second Store takes).
#include <catch2/catch.hpp>
#include <cerrno>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "core/mesh/shapes.h"
#include "proto/errors.h"
#include "server/session_errors.h"
#include "server/session_store.h"
#include "server/store/expiry.h"
#include "server/store/memory_budget.h"

using namespace deform;
using namespace deform::server;

namespace {

/// Sessions in a map; `elsewhere` are the ids another replica used lately.
class MapStore final : public Store {
 public:
  std::shared_ptr<Session> add(const std::string& id) {
    Mesh2 mesh = makeBar(3);
    MeshReport report = validateMesh(mesh);
    auto session = std::make_shared<Session>(id, id, std::move(mesh), std::move(report));
    sessions_[id] = session;
    return session;
  }
  std::set<std::string> elsewhere;

  std::shared_ptr<Session> create(std::string, Mesh2, MeshReport, std::shared_ptr<const ImageRgba8>,
                                  std::string_view) override {
    return nullptr;
  }
  std::shared_ptr<Session> find(const std::string& id) override {
    const auto it = sessions_.find(id);
    return it == sessions_.end() ? nullptr : it->second;
  }
  bool holds(const std::shared_ptr<Session>& session) const override {
    return sessions_.count(session->id()) > 0;
  }
  bool remove(const std::string& id) override { return sessions_.erase(id) > 0; }
  std::vector<std::shared_ptr<Session>> list() const override {
    std::vector<std::shared_ptr<Session>> all;
    for (const auto& entry : sessions_) all.push_back(entry.second);
    return all;
  }
  std::size_t size() const override { return sessions_.size(); }
  bool save(Session&) override { return true; }
  void flush() override {}
  bool usedElsewhereWithin(const std::string& id, std::chrono::seconds) const override {
    return elsewhere.count(id) > 0;
  }

 private:
  std::map<std::string, std::shared_ptr<Session>> sessions_;
};

struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-parts-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
};

}  // namespace

TEST_CASE("The flusher writes the sessions that changed, and only those", "[store]") {
  DataDir dir;
  std::mutex mutex;
  std::map<std::string, int> writes;  // by file name
  SessionStoreOptions options{dir.path};
  options.flushInterval = std::chrono::milliseconds(20);
  options.writeFile = [&](const std::filesystem::path& path, const std::string& content) {
    writeFileAtomically(path, content);
    std::lock_guard lock(mutex);
    ++writes[path.filename().string()];
  };
  SessionStore store(options);
  Mesh2 mesh = makeBar(3);
  const auto dragged = store.create("dragged", mesh, validateMesh(mesh));
  const auto still = store.create("still", mesh, validateMesh(mesh));
  const std::string draggedFile = dragged->id() + ".json", stillFile = still->id() + ".json";
  const auto countOf = [&](const std::string& file) {
    std::lock_guard lock(mutex);
    return writes[file];
  };
  REQUIRE(countOf(draggedFile) == 1);  // create writes before returning
  REQUIRE(countOf(stillFile) == 1);

  dragged->setPins({0, 26});
  store.persist(*dragged);
  REQUIRE(countOf(draggedFile) == 2);
  Eigen::MatrixX2d targets(2, 2);
  targets << 0, 0, 5, 2;
  dragged->deform(targets, {});
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (countOf(draggedFile) < 3 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  CHECK(countOf(draggedFile) == 3);
  // Many more rounds: nothing changed, nothing is written.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  CHECK(countOf(draggedFile) == 3);
  CHECK(countOf(stillFile) == 1);
}

TEST_CASE("Idle expiry spares kept sessions and those another replica uses", "[store]") {
  MapStore store;
  store.add("kept")->setKeep(true);
  store.add("elsewhere");
  store.elsewhere.insert("elsewhere");
  store.add("idle");
  IdleExpiry expiry(std::chrono::seconds(1));
  CHECK(expiry.expire(store) == 0);  // all used just now
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  store.add("fresh");  // used within the expiry
  CHECK(expiry.expire(store) == 1);
  CHECK_FALSE(store.find("idle"));
  CHECK(store.find("kept"));
  CHECK(store.find("elsewhere"));
  CHECK(store.find("fresh"));
  CHECK(expiry.expirations() == 1);
  CHECK(IdleExpiry(std::chrono::seconds(0)).expire(store) == 0);  // no expiry: never
}

TEST_CASE("Over the memory budget, all but the most recently used session lose their "
          "precomputations",
          "[store]") {
  MapStore store;
  std::vector<std::shared_ptr<Session>> sessions;
  for (const char* id : {"a", "b", "c"}) {
    sessions.push_back(store.add(id));
    sessions.back()->setPins({0, 26});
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

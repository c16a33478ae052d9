// Sessions and their store: ids, atomic pin updates, persistence.
#include "server/session_store.h"

#include <atomic>
#include <catch2/catch.hpp>
#include <fstream>
#include <set>
#include <thread>

#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "core/skinning/handles.h"
#include "pins_test_support.h"
#include "proto/errors.h"
#include "proto/json_text.h"
#include "server/session_errors.h"
#include "server/session_file.h"
#include "server/skinning.h"

using namespace deform;
using namespace deform::server;

namespace {

/// A temporary data directory, removed afterwards.
struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-store-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
  std::filesystem::path shapes() const { return path / "shapes"; }
  /// The directory of a stored session.
  std::filesystem::path of(const std::string& id) const { return shapes() / id; }
  /// The stored session's manifest (server/store/file_medium.h).
  proto::Json manifest(const std::string& id) const {
    return proto::parseJson(readFile(of(id) / "session.json"));
  }
};

/// A store keeping its sessions in `dataDir`.
SessionStoreOptions stored(const std::filesystem::path& dataDir,
                           std::chrono::milliseconds flushInterval = std::chrono::seconds(1)) {
  SessionStoreOptions options;
  options.dataDir = dataDir;
  options.flushInterval = flushInterval;
  return options;
}

/// The names in a directory.
std::set<std::string> entriesOf(const std::filesystem::path& directory) {
  std::set<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(directory))
    names.insert(entry.path().filename().string());
  return names;
}

std::shared_ptr<Session> addBar(SessionStore& store, const std::string& name = "bar",
                                bool keep = false) {
  Mesh2 mesh = makeBar(3);  // 9×3 vertices
  MeshReport report = validateMesh(mesh);
  return store.create(name, std::move(mesh), std::move(report), nullptr, {}, keep);
}

Eigen::MatrixX2d rowsOf(const Eigen::MatrixX2d& V, const std::vector<int>& rows) {
  Eigen::MatrixX2d out(static_cast<Eigen::Index>(rows.size()), 2);
  for (std::size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = V.row(rows[i]);
  return out;
}

}  // namespace

TEST_CASE("Session ids are 32 random hex digits", "[store]") {
  SessionStore store({});
  std::set<std::string> ids;
  for (int i = 0; i < 50; ++i) {
    const std::string id = addBar(store)->id();
    CHECK(id.size() == 32);
    CHECK(id.find_first_not_of("0123456789abcdef") == std::string::npos);
    ids.insert(id);
  }
  CHECK(ids.size() == 50);
  CHECK(store.size() == 50);
  CHECK_THROWS_AS(store.get("nope"), proto::ApiError);
}

TEST_CASE("A deform before pins is refused, and pins can be cleared", "[store]") {
  SessionStore store({});
  const auto session = addBar(store);
  const Eigen::MatrixX2d targets = Eigen::MatrixX2d::Zero(1, 2);
  CHECK_THROWS_AS(session->deform(targets, {}), SessionConflict);
  CHECK(session->setPins(vertexPins({0})) != nullptr);
  CHECK_NOTHROW(session->deform(targets, {}));
  CHECK(session->state().poseFromDeform);
  CHECK(session->setPins({}) == nullptr);
  CHECK_THROWS_AS(session->deform(targets, {}), SessionConflict);
}

TEST_CASE("A drag after another method's pose starts from that pose alone", "[store]") {
  // The session keeps an ARAP answer's warm state (its gradient) with its
  // pose, and drops it when the pose comes from elsewhere: the next drag
  // then starts from that pose as the solver would with no state. (The bar
  // is large enough for coarse levels, which are what use the state.)
  SessionStore store({});
  Mesh2 mesh = makeBar(25);
  MeshReport report = validateMesh(mesh);
  const auto session = store.create("bar", mesh, report, nullptr, {}, false);
  std::vector<int> ends;  // the left and right columns
  for (int v = 0; v < mesh.vertexCount(); ++v)
    if (mesh.vertices(v, 0) == 0.0 || mesh.vertices(v, 0) == 4.0) ends.push_back(v);
  const auto deformer = session->setPins(vertexPins(ends));
  REQUIRE(deformer);
  Eigen::MatrixX2d targets = rowsOf(mesh.vertices, ends);
  for (Eigen::Index p = 0; p < targets.rows(); ++p)
    if (targets(p, 0) == 4.0) targets(p, 1) += 0.5;
  session->deform(targets, {});

  const auto other =
      std::make_shared<const Eigen::MatrixX2d>(mesh.vertices.rowwise() + Eigen::RowVector2d(0.1, 0.2));
  session->setPose(other);
  for (Eigen::Index p = 0; p < targets.rows(); ++p)
    if (targets(p, 0) == 4.0) targets(p, 1) += 0.1;
  const ArapResult next = session->deform(targets, {});
  const ArapResult alone = deformer->solve(targets, {}, other.get());
  CHECK(next.vertices == alone.vertices);
}

TEST_CASE("Deforms racing pin updates always use a whole pin set", "[store][concurrency]") {
  SessionStore store({});
  const auto session = addBar(store);
  const std::vector<int> a = {0, 8}, b = {0, 8, 26};
  session->setPins(vertexPins(a));
  std::atomic<bool> done{false};
  std::thread pinner([&] {
    for (int k = 0; k < 200; ++k) session->setPins(vertexPins(k % 2 ? a : b));
    done = true;
  });
  int solved = 0;
  for (int k = 0; !done || k < 20; ++k) {
    const std::vector<int>& pins = k % 2 ? a : b;
    const Eigen::MatrixX2d targets = rowsOf(session->mesh().vertices, pins).array() + 0.5;
    try {
      const ArapResult result = session->deform(targets, {});
      CHECK(rowsOf(result.vertices, pins) == targets);
      ++solved;
    } catch (const InvalidInput& e) {
      CHECK(e.location() == "targets");  // the other set was current
    }
  }
  pinner.join();
  CHECK(solved > 0);
}

TEST_CASE("The store writes sessions and reads them back", "[store][persistence]") {
  DataDir dir;
  std::string id;
  Eigen::MatrixX2d pose;
  {
    SessionStore store(stored(dir.path, std::chrono::milliseconds(20)));
    const auto session = addBar(store, "kept");
    id = session->id();
    CHECK(dir.manifest(id)["name"] == "kept");
    session->setPins(vertexPins({0, 26}));
    Eigen::MatrixX2d targets(2, 2);
    targets << 0, 0, 4, 2;
    pose = session->deform(targets, {}).vertices;

    // The flusher writes the change on its own, soon.
    const auto written = [&] { return dir.manifest(id).value("pose_from_deform", false); };
    for (int wait = 0; wait < 200 && !written(); ++wait)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    CHECK(written());
  }
  // Junk beside the session is skipped with a warning: a session file of the
  // earlier layout that does not parse (set aside for inspection), what an
  // interrupted write and an interrupted creation left.
  const std::string junk = "0123456789abcdef0123456789abcdef";
  std::ofstream(dir.shapes() / (junk + ".json")) << "{not json";
  std::ofstream(dir.of(id) / "session.json.tmp") << "half";
  std::filesystem::create_directory(dir.shapes() / (".new-" + junk + "-0123456789abcdef"));

  SessionStore store(stored(dir.path));
  CHECK(store.size() == 0);  // nothing is read at start-up
  const SummaryPage listed = store.page(10, "");
  REQUIRE(listed.sessions.size() == 1);
  CHECK(listed.sessions[0].id == id);
  CHECK(listed.sessions[0].name == "kept");
  CHECK(listed.sessions[0].vertexCount == 27);
  CHECK(listed.next.empty());
  CHECK(store.find(junk) == nullptr);
  CHECK(std::filesystem::exists(dir.path / "quarantine" / (junk + ".json")));
  const auto session = store.get(id);
  CHECK(store.size() == 1);
  CHECK(session->name() == "kept");
  const Session::State state = session->state();
  CHECK(state.pins == vertexPins({0, 26}));
  CHECK(*state.pose == pose);
  CHECK(state.poseFromDeform);
  CHECK(state.deformer == nullptr);  // rebuilt by the first deform

  Eigen::MatrixX2d targets(2, 2);
  targets << 0, 0, 4, 2;
  const ArapResult again = session->deform(targets, {});
  CHECK(session->state().deformer != nullptr);
  CHECK(rowsOf(again.vertices, {0, 26}) == targets);
}

TEST_CASE("Removing a session deletes its directory", "[store][persistence]") {
  DataDir dir;
  SessionStore store(stored(dir.path));
  const auto session = addBar(store);
  const std::string id = session->id();
  REQUIRE(std::filesystem::exists(dir.of(id) / "session.json"));
  CHECK(store.remove(id));
  // Renamed away and deleted: nothing of it is left.
  CHECK(entriesOf(dir.shapes()).empty());
  CHECK_FALSE(store.remove(id));
  // A change after removal is never written back, nor does it make a directory.
  session->setPins(vertexPins({0}));
  CHECK_THROWS_AS(store.persist(*session), SessionConflict);
  store.flush();
  CHECK(entriesOf(dir.shapes()).empty());
  CHECK(store.find(id) == nullptr);
}

TEST_CASE("Session files round-trip exactly", "[store][persistence]") {
  Mesh2 mesh = makeBar(2);
  Eigen::MatrixX2d pose = mesh.vertices;
  pose(1, 0) = 0.1 + 0.2;  // not representable in few digits
  const std::string text = encodeSessionFile("0123456789abcdef0123456789abcdef", "n", mesh,
                                             vertexPins({1, 2}), pose, true);
  const SessionRecord record = decodeSessionFile(text);
  CHECK(record.name == "n");
  CHECK(record.mesh.vertices == mesh.vertices);
  CHECK(record.mesh.triangles == mesh.triangles);
  CHECK(record.pins == vertexPins({1, 2}));
  CHECK(record.pose == pose);
  CHECK(record.poseFromDeform);
  CHECK_THROWS(decodeSessionFile(R"({"format": "other"})"));
}

TEST_CASE("Session files round-trip handles and their weights record", "[store][persistence]") {
  Mesh2 mesh = makeBar(2);
  Handle bone;
  bone.type = HandleType::Bone;
  bone.vertices = {0, 1, 2};
  bone.restFrom = Eigen::Vector2d(0.1, 0.2);
  bone.restTo = Eigen::Vector2d(1.0 / 3, 0.5);
  const WeightsRecord weights{"0123456789abcdef", {1e-7, 40, false, 12.5}};
  const SessionRecord record = decodeSessionFile(encodeSessionFile(
      "0123456789abcdef0123456789abcdef", "n", mesh, {}, mesh.vertices, false, {bone}, &weights));
  REQUIRE(record.handles.size() == 1);
  CHECK(sameHandle(record.handles[0], bone));
  REQUIRE(record.weights);
  CHECK(record.weights->checksum == weights.checksum);
  CHECK(record.weights->report.iterations == 40);
  CHECK(record.weights->report.milliseconds == 12.5);
  CHECK_FALSE(record.weights->report.converged);

  // Files from before skinning have neither.
  const SessionRecord old = decodeSessionFile(
      encodeSessionFile("0123456789abcdef0123456789abcdef", "n", mesh, {}, mesh.vertices, false));
  CHECK(old.handles.empty());
  CHECK_FALSE(old.weights);
}

TEST_CASE("Weights files round-trip and refuse other sizes", "[store][persistence]") {
  Eigen::MatrixXd W(3, 2);
  W << 1, 0, 0.5, 0.5, 0.1 + 0.2, 0.7;
  const std::string bytes = encodeWeightsFile(W);
  CHECK(bytes.size() == 24 + 3 * 2 * 8);
  CHECK(decodeWeightsFile(bytes, 3, 2) == W);
  CHECK_THROWS(decodeWeightsFile(bytes, 2, 3));
  CHECK_THROWS(decodeWeightsFile(bytes.substr(0, bytes.size() - 8), 3, 2));
  CHECK_THROWS(decodeWeightsFile("DFWGHT00" + bytes.substr(8), 3, 2));
  CHECK(checksumOf(bytes) != checksumOf(encodeWeightsFile(W * 0.5)));
  CHECK(checksumOf("") == "cbf29ce484222325");
}

TEST_CASE("The store keeps weights in their own file and reads them back",
          "[store][persistence][skinning]") {
  DataDir dir;
  std::string id;
  Eigen::MatrixXd weights;
  std::filesystem::path weightsFile;
  {
    SessionStore store(stored(dir.path, std::chrono::milliseconds(20)));
    const auto session = addBar(store);
    id = session->id();
    const std::vector<Handle> handles = resolveHandles(
        session->mesh(), session->report(),
        {HandleSpec{HandleType::Point, 0, {}}, HandleSpec{HandleType::Point, 26, {}}});
    const auto first = session->setHandles(handles);
    CHECK_THROWS_AS(session->skinning(), SessionConflict);  // pending
    const auto skinning = computeSkinning(session->mesh(), handles, {}, {});
    weights = skinning->weights;
    // Another handle set came meanwhile: these weights are not for it.
    session->setHandles({handles[0]});
    CHECK_FALSE(session->finishWeights(first.generation, skinning));
    // The same set again: they serve, whichever request computed them.
    const auto again = session->setHandles(handles);
    CHECK(again.generation > first.generation);
    CHECK(session->finishWeights(first.generation, skinning));
    CHECK(session->skinning() == skinning);
    CHECK(session->finishWeights(again.generation, skinning));
    store.flush();
    const proto::Json manifest = dir.manifest(id);
    REQUIRE(manifest.contains("weights"));
    CHECK(manifest["weights"]["iterations"] == skinning->report.iterations);
    const std::string name = manifest["weights"]["file"];
    CHECK(name.rfind("weights-", 0) == 0);
    weightsFile = dir.of(id) / name;
    CHECK(std::filesystem::exists(weightsFile));
  }
  {
    SessionStore store(stored(dir.path));
    const Session::State state = store.get(id)->state();
    REQUIRE(state.skinning);
    CHECK(state.skinning->weights == weights);
    CHECK(state.handles.size() == 2);

    // Clearing the handles removes the weights file.
    store.get(id)->setHandles({});
    store.flush();
    CHECK_FALSE(dir.manifest(id).contains("weights"));
    CHECK_FALSE(std::filesystem::exists(weightsFile));
    for (const std::string& name : entriesOf(dir.of(id))) CHECK(name.rfind("weights-", 0) != 0);
  }
  SessionStore store(stored(dir.path));
  CHECK(store.get(id)->state().handles.empty());
}

TEST_CASE("Stores sharing a data directory serve each other's sessions, and see changes",
          "[store][persistence][shared]") {
  DataDir dir;
  SessionStore a(stored(dir.path, std::chrono::milliseconds(20)));
  SessionStore b(stored(dir.path, std::chrono::milliseconds(20)));
  const auto created = addBar(a, "shared");
  const std::string id = created->id();
  const auto pinsOnDisk = [&] { return dir.manifest(id)["pins"].get<std::vector<int>>(); };

  // b started before the session existed: it reads the file on first use.
  CHECK(b.size() == 0);
  const auto seen = b.get(id);
  CHECK(seen->name() == "shared");
  CHECK(seen->mesh().vertices == created->mesh().vertices);
  CHECK(b.get(id) == seen);  // read once

  // b changes it; a's copy is out of date and is replaced by the file's.
  seen->setPins(vertexPins({0, 26}));
  b.persist(*seen);
  const auto refreshed = a.get(id);
  CHECK(refreshed != created);
  CHECK(refreshed->state().pins == vertexPins({0, 26}));
  CHECK_FALSE(a.holds(created));
  // The stale copy is never written over the newer file: a change that must
  // be stored is refused.
  created->setPins(vertexPins({1}));
  CHECK_THROWS_AS(a.persist(*created), SessionConflict);
  a.flush();
  CHECK(pinsOnDisk() == std::vector<int>{0, 26});

  // a's own writes do not make it read the file again.
  Eigen::MatrixX2d targets(2, 2);
  targets << 0, 0, 4, 2;
  refreshed->deform(targets, {});
  a.persist(*refreshed);
  CHECK(a.get(id) == refreshed);

  // b's copy has not looked at the file since a wrote it: a drag there (left
  // to b's flusher) and a pin change must not overwrite a's version either.
  seen->deform(targets, {});
  b.flush();
  seen->setPins(vertexPins({5, 20}));
  CHECK_THROWS_AS(b.persist(*seen), SessionConflict);
  CHECK(pinsOnDisk() == std::vector<int>{0, 26});
  CHECK(b.get(id) != seen);  // b reads a's version
  CHECK(b.get(id)->state().pins == vertexPins({0, 26}));

  // Removed by b: a forgets it.
  CHECK(b.remove(id));
  CHECK(a.find(id) == nullptr);
  CHECK(a.size() == 0);
  // Ids that are not session ids never reach the disk.
  CHECK(a.find("../shapes/x") == nullptr);
}

TEST_CASE("Over the memory budget the least recently used sessions drop their factorizations",
          "[store][budget]") {
  // A fake resident size: over the budget for the first `overChecks` reads.
  int overChecks = 0;
  SessionStoreOptions options;
  options.memoryBudgetBytes = 1000;
  options.residentBytes = [&]() -> std::size_t { return overChecks-- > 0 ? 5000 : 100; };
  SessionStore store(options);
  const Eigen::MatrixX2d targets = (Eigen::MatrixX2d(2, 2) << 0, 0, 4, 2).finished();
  std::vector<std::shared_ptr<Session>> sessions;
  for (int i = 0; i < 4; ++i) {
    sessions.push_back(addBar(store, "s" + std::to_string(i)));
    sessions.back()->setPins(vertexPins({0, 26}));
    sessions.back()->deform(targets, {});
  }
  const auto used = [&](int i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    store.get(sessions[i]->id());
  };
  // Least recently used first: 0, 2, 3, then 1.
  for (int i : {0, 2, 3, 1}) used(i);
  const auto held = [&] {
    std::vector<bool> out;
    for (const auto& session : sessions) out.push_back(session->hasPrecomputed());
    return out;
  };

  CHECK(store.trimToBudget() == 0);  // under the budget
  CHECK(held() == std::vector<bool>{true, true, true, true});

  overChecks = 1;  // over before, under after the first drop
  CHECK(store.trimToBudget() == 1);
  CHECK(held() == std::vector<bool>{false, true, true, true});

  overChecks = 1000;  // never under: all but the most recently used drop
  CHECK(store.trimToBudget() == 2);
  CHECK(held() == std::vector<bool>{false, true, false, false});
  CHECK(store.evictions() == 3);

  // Rebuilt on demand: the same pose as a session that kept its factorization.
  const Eigen::MatrixX2d rebuilt = sessions[0]->deform(targets, {}).vertices;
  CHECK(sessions[0]->hasPrecomputed());
  CHECK(rebuilt == sessions[1]->deform(targets, {}).vertices);
}

TEST_CASE("Idle sessions expire, directory and all, unless kept or used elsewhere",
          "[store][expiry]") {
  DataDir dir;
  SessionStoreOptions options;
  options.dataDir = dir.path;
  options.flushInterval = std::chrono::milliseconds(50);
  options.idleExpiry = std::chrono::seconds(1);
  SessionStore store(options);
  const auto idle = addBar(store, "idle");
  const auto kept = addBar(store, "kept", true);
  CHECK(std::filesystem::exists(dir.of(kept->id()) / "keep"));
  const auto busy = addBar(store, "busy");
  const auto elsewhere = addBar(store, "elsewhere");
  const std::filesystem::path idleDirectory = dir.of(idle->id());
  REQUIRE(std::filesystem::exists(idleDirectory));

  // Another process serving "elsewhere" marks it used as it uses it.
  SessionStoreOptions otherOptions = options;
  otherOptions.flushInterval = std::chrono::hours(1);
  otherOptions.idleExpiry = std::chrono::seconds(1);
  SessionStore other(otherOptions);

  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(2500);
  while (std::chrono::steady_clock::now() < until) {
    store.get(busy->id());
    other.get(elsewhere->id());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  CHECK(store.find(idle->id()) == nullptr);
  CHECK_FALSE(std::filesystem::exists(idleDirectory));
  CHECK(store.expirations() >= 1);
  CHECK(store.find(kept->id()) == kept);
  CHECK(store.find(busy->id()) == busy);
  CHECK(store.find(elsewhere->id()) != nullptr);
}

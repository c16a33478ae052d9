// The store under faults: deleted sessions that must stay deleted, stored
// files that cannot be read, a disk that is full, results that overflow, a
// data directory of the earlier layout.
#include <catch2/catch.hpp>
#include <cerrno>
#include <fstream>
#include <random>
#include <set>

#include "core/base/errors.h"
#include "core/mesh/pins.h"
#include "core/mesh/shapes.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "server/app.h"
#include "server/session_errors.h"
#include "server/session_file.h"
#include "server/session_store.h"
#include "server/skinning.h"
#include "server/store/blob.h"

#include "app_test_support.h"
#include "pins_test_support.h"

using namespace deform;
using namespace deform::server;
using deform::test::call;
using deform::test::json;
using proto::Json;

namespace {

/// A temporary data directory, removed afterwards.
struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-faults-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
  std::filesystem::path shapes() const { return path / "shapes"; }
  /// The directory of a stored session (server/store/file_medium.h).
  std::filesystem::path of(const std::string& id) const { return shapes() / id; }
  Json manifest(const std::string& id) const {
    return proto::parseJson(readFile(of(id) / "session.json"));
  }
  /// The file of a part, as the manifest names it.
  std::filesystem::path part(const std::string& id, const Json& name) const {
    return of(id) / name.get<std::string>();
  }
};

/// A store keeping its sessions in `dir`.
SessionStoreOptions storedIn(const DataDir& dir) {
  SessionStoreOptions options;
  options.dataDir = dir.path;
  return options;
}

std::shared_ptr<Session> addBar(SessionStore& store, const std::string& name = "bar") {
  Mesh2 mesh = makeBar(3);  // 9×3 vertices
  MeshReport report = validateMesh(mesh);
  return store.create(name, std::move(mesh), std::move(report));
}

void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

/// Flips one bit of a file, keeping its size.
void flipBit(const std::filesystem::path& path, std::size_t offset) {
  std::string bytes = readFile(path);
  REQUIRE(offset < bytes.size());
  bytes[offset] ^= 1;
  writeText(path, bytes);
}

/// The names in a directory.
std::set<std::string> entriesOf(const std::filesystem::path& directory) {
  std::set<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(directory))
    names.insert(entry.path().filename().string());
  return names;
}

/// Whether `folder` has an entry whose name begins with `prefix`.
bool hasEntryStarting(const std::filesystem::path& folder, const std::string& prefix) {
  if (!std::filesystem::exists(folder)) return false;
  for (const std::string& name : entriesOf(folder))
    if (name.rfind(prefix, 0) == 0) return true;
  return false;
}

std::string errorCode(const Response& response) {
  return json(response)["error"]["code"].get<std::string>();
}

/// A disk that can be made to fail with a given errno.
struct FailingDisk {
  int error = 0;  // 0: writes succeed
  std::function<void(const std::filesystem::path&, const std::string&)> writer() {
    return [this](const std::filesystem::path& path, const std::string& content) {
      if (error != 0) throw StorageError("cannot write " + path.string() + ": injected", error);
      writeFileAtomically(path, content);
    };
  }
};

}  // namespace

TEST_CASE("A deleted session is never read back nor written again, also after a restart",
          "[store][faults]") {
  DataDir dir;
  std::string id, other;
  {
    SessionStore store(storedIn(dir));
    const auto session = addBar(store);
    id = session->id();
    other = addBar(store, "other")->id();
    // A request in flight holds the session while it is deleted.
    const auto held = store.find(id);
    REQUIRE(held);
    REQUIRE(store.remove(id));
    // Renamed away and deleted: nothing of it is left.
    CHECK(entriesOf(dir.shapes()) == std::set<std::string>{other});
    // Its change is refused, and nothing reaches the disk: the write path
    // never creates a directory.
    Session::Change change = held->beginChange();
    held->setPins(vertexPins({0, 1}));
    CHECK_THROWS_AS(store.commit(change), SessionConflict);
    held->setPins(vertexPins({0, 2}));  // left to the flusher
    store.flush();
    CHECK(entriesOf(dir.shapes()) == std::set<std::string>{other});
    CHECK_FALSE(store.find(id));
  }
  {
    SessionStore restarted(storedIn(dir));
    CHECK_FALSE(restarted.find(id));
    const SummaryPage page = restarted.page(10, "");
    REQUIRE(page.sessions.size() == 1);
    CHECK(page.sessions[0].id == other);
    CHECK(restarted.find(other));
  }
  CHECK(entriesOf(dir.shapes()) == std::set<std::string>{other});
}

TEST_CASE("Another store's deletion is seen, and its stale copy never brings the session back",
          "[store][faults]") {
  DataDir dir;
  SessionStore a(storedIn(dir)), b(storedIn(dir));
  const auto session = addBar(a);
  const std::string id = session->id();
  const auto copy = b.find(id);
  REQUIRE(copy);
  REQUIRE(a.remove(id));
  // b still holds its copy; its next write must not bring the session back.
  Session::Change change = copy->beginChange();
  copy->setPins(vertexPins({0}));
  CHECK_THROWS_AS(b.commit(change), SessionConflict);
  b.flush();
  CHECK(entriesOf(dir.shapes()).empty());
  CHECK_FALSE(b.find(id));
  CHECK(b.size() == 0);
}

TEST_CASE("A stored pose that cannot be read is replaced by the rest pose; the session stays",
          "[store][faults]") {
  DataDir dir;
  std::string id;
  {
    SessionStore store(storedIn(dir));
    const auto session = addBar(store);
    id = session->id();
    Session::Change change = session->beginChange();
    session->setPins(vertexPins({0, 8}));
    store.commit(change);
    Eigen::MatrixX2d targets(2, 2);
    targets << 0, 0.5, 8, 0.5;
    session->deform(targets, {});
    CHECK_FALSE(session->storePose("bad", session->state().pose));
    store.persist(*session);
  }
  // A bit of the pose and of the stored pose flipped on disk: only their
  // checksums can tell.
  const Json before = dir.manifest(id);
  const std::filesystem::path poseFile = dir.part(id, before.at("pose"));
  flipBit(poseFile, 30);
  flipBit(dir.part(id, before.at("poses").at("bad")), 30);
  SessionStore restarted(storedIn(dir));
  const auto session = restarted.find(id);
  REQUIRE(session);
  const Session::State state = session->state();
  CHECK(state.pins == vertexPins({0, 8}));
  CHECK(*state.pose == session->mesh().vertices);
  CHECK(session->poseNames().empty());
  // Repaired on disk too.
  restarted.flush();
  const Json after = dir.manifest(id);
  CHECK(after.at("pins").get<std::vector<int>>() == std::vector<int>{0, 8});
  REQUIRE(after.contains("pose"));
  CHECK(after.at("pose") != before.at("pose"));
  CHECK(decodePoseBlob(readFile(dir.part(id, after.at("pose"))), session->mesh().vertexCount()) ==
        session->mesh().vertices);
  CHECK_FALSE(std::filesystem::exists(poseFile));
  CHECK_FALSE(after.at("poses").contains("bad"));  // removed, not damage read again and again
}

TEST_CASE("A stored session that cannot be read is quarantined, and the others are served",
          "[store][faults]") {
  DataDir dir;
  std::string good, badManifest, badMesh;
  {
    SessionStore store(storedIn(dir));
    good = addBar(store, "good")->id();
    badManifest = addBar(store, "bad manifest")->id();
    badMesh = addBar(store, "bad mesh")->id();
  }
  writeText(dir.of(badManifest) / "session.json", "{\"format\": \"deform-session\", \"truncat");
  flipBit(dir.part(badMesh, dir.manifest(badMesh).at("mesh")), 30);
  // And a session file of the earlier layout, cut short.
  const std::string badLegacy = "0123456789abcdef0123456789abcdef";
  writeText(dir.shapes() / (badLegacy + ".json"), "{\"format\": \"deform-session\", \"truncat");

  SessionStore restarted(storedIn(dir));
  CHECK(restarted.find(good));
  const std::filesystem::path quarantine = dir.path / "quarantine";
  for (const std::string& bad : {badManifest, badMesh}) {
    INFO(bad);
    CHECK_FALSE(restarted.find(bad));
    CHECK_FALSE(std::filesystem::exists(dir.of(bad)));
    CHECK(hasEntryStarting(quarantine, bad + "-"));
    CHECK_FALSE(restarted.find(bad));  // and stays away
  }
  CHECK_FALSE(restarted.find(badLegacy));
  CHECK_FALSE(std::filesystem::exists(dir.shapes() / (badLegacy + ".json")));
  CHECK(std::filesystem::exists(quarantine / (badLegacy + ".json")));
  // The others are listed and served.
  const SummaryPage page = restarted.page(10, "");
  REQUIRE(page.sessions.size() == 1);
  CHECK(page.sessions[0].id == good);
  CHECK(entriesOf(dir.shapes()) == std::set<std::string>{good});
}

TEST_CASE("On a full disk a stored change answers 507 and is not made", "[store][faults][app]") {
  DataDir dir;
  FailingDisk disk;
  AppOptions options;
  options.dataDir = dir.path;
  options.createSample = false;
  options.writeFile = disk.writer();
  App app(options);
  Mesh2 bar = makeBar(3);
  const Response created = call(app, "POST", "/v1/shapes",
                                proto::dumpJson({{"mesh", proto::meshJson(bar)}, {"name", "bar"}}));
  REQUIRE(created.status == 201);
  const std::string id = json(created)["id"];
  const std::string shape = "/v1/shapes/" + id;
  REQUIRE(call(app, "PUT", shape + "/pins", R"({"pins": [{"vertex": 0}, {"vertex": 8}]})").status ==
          200);
  REQUIRE(call(app, "POST", shape + "/poses", R"({"name": "A"})").status == 201);

  disk.error = ENOSPC;
  const Response pins = call(app, "PUT", shape + "/pins", R"({"pins": [{"vertex": 1}]})");
  CHECK(pins.status == 507);
  CHECK(errorCode(pins) == "insufficient_storage");
  const Response pose = call(app, "POST", shape + "/poses", R"({"name": "B"})");
  CHECK(pose.status == 507);
  const Response removed = call(app, "DELETE", shape + "/poses/A");
  CHECK(removed.status == 507);
  const Response handles =
      call(app, "PUT", shape + "/handles", R"({"handles": [{"type": "point", "vertex": 0}]})");
  CHECK(handles.status == 507);
  const Response another = call(app, "POST", "/v1/shapes",
                                proto::dumpJson({{"mesh", proto::meshJson(bar)}, {"name", "x"}}));
  CHECK(another.status == 507);
  // The shape that could not be stored left nothing behind.
  CHECK(entriesOf(dir.shapes()) == std::set<std::string>{id});
  disk.error = EIO;
  const Response io = call(app, "PUT", shape + "/pins", R"({"pins": [{"vertex": 2}]})");
  CHECK(io.status == 503);
  CHECK(errorCode(io) == "storage_unavailable");

  // Nothing of it is visible.
  const Json now = json(call(app, "GET", shape));
  REQUIRE(now["pins"].size() == 2);
  CHECK(now["pins"][0]["vertex"] == 0);
  CHECK(now["pins"][1]["vertex"] == 8);
  CHECK(!now.contains("handles"));
  const Json poses = json(call(app, "GET", shape + "/poses"))["poses"];
  REQUIRE(poses.size() == 1);
  CHECK(poses[0]["name"] == "A");
  CHECK(json(call(app, "GET", "/v1/shapes"))["shapes"].size() == 1);
  // The old pins still deform; with the disk back the same change is made.
  CHECK(call(app, "POST", shape + "/deform", R"({"method": "arap", "targets": [[0, 0], [4, 1]]})")
            .status == 200);
  disk.error = 0;
  CHECK(call(app, "PUT", shape + "/pins", R"({"pins": [{"vertex": 1}]})").status == 200);
  CHECK(json(call(app, "GET", shape))["pins"].size() == 1);
}

/// A session as the earlier store wrote it: <id>.json, and <id>.weights
/// when it has weights.
struct LegacySession {
  std::string id, name;
  Mesh2 mesh = makeBar(3);
  std::vector<int> pins;  // vertices
  Eigen::MatrixX2d pose;
  bool poseFromDeform = false;
  std::vector<Handle> handles;
  std::shared_ptr<const Skinning> skinning;
  std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses;

  /// The session file's JSON.
  Json file() const {
    WeightsRecord weights;
    if (skinning) weights = {checksumOf(encodeWeightsFile(skinning->weights)), skinning->report};
    return proto::parseJson(encodeSessionFile(id, name, mesh, vertexPins(pins), pose,
                                              poseFromDeform, handles,
                                              skinning ? &weights : nullptr, nullptr, &poses));
  }
  void write(const DataDir& dir, const Json& file) const {
    std::filesystem::create_directories(dir.shapes());
    writeText(dir.shapes() / (id + ".json"), proto::dumpJson(file));
    if (skinning) writeText(dir.shapes() / (id + ".weights"), encodeWeightsFile(skinning->weights));
  }

  /// Checks that `session` is this one, whole.
  void check(const Session& session) const {
    CHECK(session.id() == id);
    CHECK(session.name() == name);
    CHECK(session.mesh().vertices == mesh.vertices);
    CHECK(session.mesh().triangles == mesh.triangles);
    const Session::State state = session.state();
    CHECK(state.pins == vertexPins(pins));
    CHECK(*state.pose == pose);
    CHECK(state.poseFromDeform == poseFromDeform);
    REQUIRE(state.handles.size() == handles.size());
    for (std::size_t h = 0; h < handles.size(); ++h) CHECK(sameHandle(state.handles[h], handles[h]));
    REQUIRE(state.skinning);
    CHECK(state.skinning->weights == skinning->weights);  // stored, not recomputed
    CHECK(state.skinning->report.iterations == skinning->report.iterations);
    CHECK(state.skinning->report.milliseconds == skinning->report.milliseconds);
    std::vector<std::string> names;
    for (const auto& [name, pose] : poses) names.push_back(name);
    REQUIRE(session.poseNames() == names);
    for (const auto& [name, pose] : poses) CHECK(*session.pose(name) == *pose);
  }
};

TEST_CASE("A data directory of the earlier layout is served after the upgrade, then converted",
          "[store][faults][legacy]") {
  DataDir dir;
  LegacySession old;
  old.id = "00112233445566778899aabbccddeeff";
  old.name = "old";
  old.pins = {0, 26};
  old.pose = old.mesh.vertices;
  old.pose(26, 1) += 0.1 + 0.2;  // not representable in few digits
  old.poseFromDeform = true;
  Mesh2 validated = old.mesh;
  old.handles = resolveHandles(old.mesh, validateMesh(validated),
                               {HandleSpec{HandleType::Point, 0, {}},
                                HandleSpec{HandleType::Point, 26, {}}});
  old.skinning = computeSkinning(old.mesh, old.handles, {}, {});
  old.poses = {{"raised", std::make_shared<const Eigen::MatrixX2d>(old.pose * 1.5)},
               {"rest", std::make_shared<const Eigen::MatrixX2d>(old.mesh.vertices)}};
  old.write(dir, old.file());

  // And one whose poses an earlier version wrote as nulls (an overflowing
  // drag): served with the rest pose and without them.
  LegacySession nulls = old;
  nulls.id = "ffeeddccbbaa99887766554433221100";
  nulls.name = "nulls";
  Json file = nulls.file();
  for (auto& row : file["pose"]) row = Json::array({nullptr, nullptr});
  file["poses"] = {{"bad", file["pose"]}};
  nulls.write(dir, file);
  nulls.pose = nulls.mesh.vertices;
  nulls.poseFromDeform = false;
  nulls.poses.clear();

  {
    SessionStore store(storedIn(dir));
    const auto session = store.find(old.id);
    REQUIRE(session);
    old.check(*session);
    // Listed with it, in id order; listing converts too.
    const SummaryPage page = store.page(10, "");
    REQUIRE(page.sessions.size() == 2);
    CHECK(page.sessions[0].id == old.id);
    CHECK(page.sessions[0].name == "old");
    CHECK(page.sessions[0].vertexCount == 27);
    CHECK(page.sessions[1].id == nulls.id);
    const auto repaired = store.find(nulls.id);
    REQUIRE(repaired);
    nulls.check(*repaired);
  }
  // Now in the directory layout, the earlier files gone.
  CHECK(entriesOf(dir.shapes()) == std::set<std::string>{old.id, nulls.id});
  const Json manifest = dir.manifest(old.id);
  CHECK(manifest.at("name") == "old");
  CHECK(manifest.at("pins").get<std::vector<int>>() == old.pins);
  CHECK(manifest.at("pose_from_deform") == true);
  CHECK(manifest.at("handles").size() == 2);
  CHECK(decodeWeightsBlob(readFile(dir.part(old.id, manifest.at("weights").at("file"))), 27, 2) ==
        old.skinning->weights);
  CHECK(decodePoseBlob(readFile(dir.part(old.id, manifest.at("poses").at("raised"))), 27) ==
        *old.poses.at("raised"));
  CHECK_FALSE(dir.manifest(nulls.id).at("poses").contains("bad"));

  // Read from the new layout alone after another restart, whole.
  SessionStore restarted(storedIn(dir));
  const auto session = restarted.find(old.id);
  REQUIRE(session);
  old.check(*session);
  const auto repaired = restarted.find(nulls.id);
  REQUIRE(repaired);
  nulls.check(*repaired);
}

/// The README's strip, pinned at 0, 4, 3 and 7: its path under /v1/shapes.
std::string pinnedStrip(App& app) {
  const std::string strip =
      R"({"name": "strip", "mesh": {"vertices": [[0,0],[1,0],[2,0],[3,0],[0,1],[1,1],[2,1],[3,1]],
          "triangles": [[0,1,5],[0,5,4],[1,2,6],[1,6,5],[2,3,7],[2,7,6]]}})";
  const std::string shape =
      "/v1/shapes/" + json(call(app, "POST", "/v1/shapes", strip))["id"].get<std::string>();
  REQUIRE(call(app, "PUT", shape + "/pins",
               R"({"pins": [{"vertex": 0}, {"vertex": 4}, {"vertex": 3}, {"vertex": 7}]})")
              .status == 200);
  return shape;
}

TEST_CASE("A drag or blend that overflows is a 422 that changes nothing", "[store][faults][app]") {
  AppOptions options;
  options.createSample = false;
  App app(options);
  const std::string shape = pinnedStrip(app);
  const std::string good = R"({"method": "arap", "targets": [[0,0],[0,1],[2,2],[1.5,2.8]]})";
  REQUIRE(call(app, "POST", shape + "/deform", good).status == 200);
  for (const char* method : {"arap", "arap-two-step", "tps", "affine", "mls-rigid"}) {
    INFO(method);
    const Response far = call(app, "POST", shape + "/deform",
                              std::string(R"({"method": ")") + method +
                                  R"(", "targets": [[0,0],[0,1],[1e308,1e308],[-1e308,1e308]]})");
    CHECK((far.status == 422 || far.status == 200));
    if (far.status == 200) {
      // Finite after all: every coordinate is a number.
      const Json answer = json(far);
      for (const auto& row : answer["vertices"]) CHECK(row[0].is_number());
    } else {
      CHECK(json(far)["error"]["field"] == "/targets");
    }
  }
  // The ARAP overflow specifically is refused, and the pose is untouched.
  REQUIRE(call(app, "POST", shape + "/deform", good).status == 200);
  const Json before = json(call(app, "GET", shape))["pose"];
  const Response arap =
      call(app, "POST", shape + "/deform",
           R"({"method": "arap", "targets": [[0,0],[0,1],[1e308,1e308],[-1e308,1e308]]})");
  CHECK(arap.status == 422);
  CHECK(json(call(app, "GET", shape))["pose"] == before);
  CHECK(call(app, "POST", shape + "/deform", good).status == 200);

  // LBS with transforms near the largest double.
  REQUIRE(call(app, "PUT", shape + "/handles",
               R"({"handles": [{"type": "point", "vertex": 0}, {"type": "point", "vertex": 7}]})")
              .status == 200);
  const Json beforeLbs = json(call(app, "GET", shape))["pose"];
  const Response lbs =
      call(app, "POST", shape + "/deform",
           R"({"method": "lbs", "transforms": [[[1e308, 1e308, 1e308], [1e308, 1e308, 1e308]],
                                                                  [[1, 0, 0], [0, 1, 0]]]})");
  CHECK(lbs.status == 422);
  CHECK(json(call(app, "GET", shape))["pose"] == beforeLbs);

  // Interpolation towards a pose near the largest double: extrapolated, or
  // as rigidly as possible.
  const std::string far =
      R"({"vertices": [[0,0],[1e308,0],[2,0],[3,0],[0,1],[1,1],[2,1],[-1e308,1e308]]})";
  const Response linear =
      call(app, "POST", shape + "/interpolate",
           R"({"from": "rest", "to": )" + far + R"(, "t": [2], "method": "linear"})");
  CHECK(linear.status == 422);
  const Response rigid =
      call(app, "POST", shape + "/interpolate",
           R"({"from": "rest", "to": )" + far + R"(, "t": [0.5], "method": "arap"})");
  CHECK((rigid.status == 422 || rigid.status == 200));
  CHECK(rigid.body.find("null") == std::string::npos);
  const Json after = json(call(app, "GET", shape));
  for (const auto& row : after["pose"]) CHECK(row[0].is_number());
}

TEST_CASE("A pose far from the shape, left by an LBS blend, does not make later drags fail",
          "[store][faults][app]") {
  AppOptions options;
  options.createSample = false;
  App app(options);
  const std::string shape = pinnedStrip(app);
  const std::string good = R"({"method": "arap", "targets": [[0,0],[0,1],[2,2],[1.5,2.8]]})";
  const Response first = call(app, "POST", shape + "/deform", good);
  REQUIRE(first.status == 200);
  REQUIRE(call(app, "PUT", shape + "/handles",
               R"({"handles": [{"type": "point", "vertex": 0}, {"type": "point", "vertex": 3}]})")
              .status == 200);
  // Finite, but near the largest double: the blend is answered, and becomes
  // the pose the next ARAP drag would start from.
  const Response huge =
      call(app, "POST", shape + "/deform",
           R"({"method": "lbs", "transforms": [{"scale": 1e308, "translate": [1e308, 1e308]},
                                          {"target": [1e308, -1e308]}]})");
  REQUIRE((huge.status == 200 || huge.status == 422));
  INFO("the blend answered " << huge.status);
  const Response drag = call(app, "POST", shape + "/deform", good);
  CHECK(drag.status == 200);
  // Solved afresh from the rest pose, as the first drag was: the same answer.
  CHECK(json(drag)["vertices"] == json(first)["vertices"]);
  // And the drags after it go on from there.
  CHECK(call(app, "POST", shape + "/deform", good).status == 200);
}

// The store under faults: deleted sessions that must stay deleted, stored
// files that cannot be read, a disk that is full, results that overflow.
#include <catch2/catch.hpp>
#include <cerrno>
#include <fstream>
#include <random>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "server/app.h"
#include "server/session_errors.h"
#include "server/session_file.h"
#include "server/session_store.h"

using namespace deform;
using namespace deform::server;
using proto::Json;

namespace {

/// A temporary data directory, removed afterwards.
struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-faults-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
  std::filesystem::path shapes() const { return path / "shapes"; }
};

std::shared_ptr<Session> addBar(SessionStore& store, const std::string& name = "bar") {
  Mesh2 mesh = makeBar(3);  // 9×3 vertices
  MeshReport report = validateMesh(mesh);
  return store.create(name, std::move(mesh), std::move(report));
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

Response call(const App& app, const std::string& method, const std::string& path,
              const std::string& body = "") {
  Request request;
  request.method = method;
  request.path = path;
  request.body = body;
  if (!body.empty()) request.headers.emplace("Content-Type", "application/json");
  return app.router().handle(request);
}

Json json(const Response& response) { return proto::parseJson(response.body); }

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
  std::string id;
  {
    SessionStore store({dir.path});
    const auto session = addBar(store);
    id = session->id();
    // A request in flight holds the session while it is deleted.
    const auto held = store.find(id);
    REQUIRE(held);
    REQUIRE(store.remove(id));
    CHECK(std::filesystem::exists(dir.shapes() / (id + ".deleted")));
    // Its change is refused, and nothing reaches the disk.
    Session::Change change = held->beginChange();
    held->setPins({0, 1});
    CHECK_THROWS_AS(store.commit(change), SessionConflict);
    store.flush();
    CHECK_FALSE(std::filesystem::exists(dir.shapes() / (id + ".json")));
    CHECK_FALSE(store.find(id));
  }
  // A file written back by a racing write (as a process sharing the
  // directory might) is not served: the tombstone wins, and it is removed.
  {
    SessionStore other({dir.path});
    const auto session = addBar(other);
    std::filesystem::copy_file(dir.shapes() / (session->id() + ".json"),
                               dir.shapes() / (id + ".json"));
  }
  {
    SessionStore restarted({dir.path});
    CHECK_FALSE(restarted.find(id));
    CHECK(restarted.size() == 1);
  }
  CHECK_FALSE(std::filesystem::exists(dir.shapes() / (id + ".json")));
}

TEST_CASE("Another store's deletion is seen through the tombstone", "[store][faults]") {
  DataDir dir;
  SessionStore a({dir.path}), b({dir.path});
  const auto session = addBar(a);
  const std::string id = session->id();
  const auto copy = b.find(id);
  REQUIRE(copy);
  REQUIRE(a.remove(id));
  // b still holds its copy; its next write must not bring the file back.
  Session::Change change = copy->beginChange();
  copy->setPins({0});
  CHECK_THROWS_AS(b.commit(change), SessionConflict);
  b.flush();
  CHECK_FALSE(std::filesystem::exists(dir.shapes() / (id + ".json")));
  CHECK_FALSE(b.find(id));
}

TEST_CASE("A stored pose that cannot be read is replaced by the rest pose; the session stays",
          "[store][faults]") {
  DataDir dir;
  std::string id;
  {
    SessionStore store({dir.path});
    const auto session = addBar(store);
    id = session->id();
    Session::Change change = session->beginChange();
    session->setPins({0, 8});
    store.commit(change);
  }
  // An earlier version wrote a pose of nulls (an overflowing drag).
  const auto file = dir.shapes() / (id + ".json");
  Json stored = proto::parseJson(readText(file));
  for (auto& row : stored["pose"]) row = Json::array({nullptr, nullptr});
  stored["poses"] = {{"bad", stored["pose"]}};
  writeText(file, stored.dump());
  SessionStore restarted({dir.path});
  const auto session = restarted.find(id);
  REQUIRE(session);
  const Session::State state = session->state();
  CHECK(state.pins == std::vector<int>{0, 8});
  CHECK(*state.pose == session->mesh().vertices);
  CHECK(session->poseNames().empty());
  // Repaired on disk too.
  restarted.flush();
  CHECK(proto::parseJson(readText(file))["pose"][0][0].is_number());
}

TEST_CASE("A stored session that cannot be read is quarantined, and the others are served",
          "[store][faults]") {
  DataDir dir;
  std::string good, bad;
  {
    SessionStore store({dir.path});
    good = addBar(store, "good")->id();
    bad = addBar(store, "bad")->id();
  }
  writeText(dir.shapes() / (bad + ".json"), "{\"format\": \"deform-session\", \"truncat");
  SessionStore restarted({dir.path});
  CHECK(restarted.find(good));
  CHECK_FALSE(restarted.find(bad));
  CHECK_FALSE(std::filesystem::exists(dir.shapes() / (bad + ".json")));
  CHECK(std::filesystem::exists(dir.path / "quarantine" / (bad + ".json")));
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

// The directory medium: the binary parts' codecs, what a write touches on
// disk, compare-and-swap between processes, removal, the conversion of
// FileStore's sessions, and damaged or unwritable files. The general
// Medium contract is checked by its own suite.
#include "server/store/file_medium.h"

#include <sys/stat.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cerrno>
#include <cmath>
#include <fstream>
#include <limits>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "core/mesh/shapes.h"
#include "pins_test_support.h"
#include "server/session_file.h"
#include "server/store/blob.h"
#include "server/store/part_text.h"

using namespace deform;
using namespace deform::server;

namespace {

/// A temporary data directory, removed afterwards.
struct DataDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("deform-medium-test-" + std::to_string(std::random_device()()));
  ~DataDir() { std::filesystem::remove_all(path); }
  std::filesystem::path shapes() const { return path / "shapes"; }
};

std::string idOf(int n) {
  char text[33];
  std::snprintf(text, sizeof text, "%032x", n);
  return text;
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

/// Every file below `root` with its content.
std::map<std::string, std::string> snapshot(const std::filesystem::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(root))
    if (entry.is_regular_file())
      files[std::filesystem::relative(entry.path(), root).string()] = readText(entry.path());
  return files;
}

/// The one file of the session's directory whose name starts with `prefix`.
std::filesystem::path partFile(const DataDir& dir, const std::string& id,
                               const std::string& prefix) {
  std::vector<std::filesystem::path> found;
  for (const auto& entry : std::filesystem::directory_iterator(dir.shapes() / id))
    if (entry.path().filename().string().rfind(prefix, 0) == 0) found.push_back(entry.path());
  REQUIRE(found.size() == 1);
  return found.front();
}

Eigen::MatrixX2d randomPose(Eigen::Index rows, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> number(-1e6, 1e6);
  Eigen::MatrixX2d pose(rows, 2);
  for (Eigen::Index i = 0; i < rows; ++i) pose.row(i) << number(random), number(random) * 1e-9;
  return pose;
}

NewSession newSession(const std::string& id, const Mesh2& mesh, bool keep = false) {
  NewSession session;
  session.summary = {id, "shape " + id.substr(28), mesh.vertexCount(), mesh.triangleCount(), 1};
  session.mesh = &mesh;
  session.keep = keep;
  return session;
}

/// Two media sharing one directory, as two processes would.
struct SharedDirectory {
  DataDir dir;
  FileMedium medium{dir.path}, other{dir.path};
  const Mesh2 mesh = makeBar(3);
};

Medium::Outcome writePins(Medium& medium, const std::string& id, std::uint64_t version,
                          const std::vector<int>& vertices) {
  const std::vector<MeshPin> pins = vertexPins(vertices);
  SessionDelta delta;
  delta.pins = &pins;
  return medium.write(id, version, delta);
}

void flipByte(const std::filesystem::path& file, std::size_t at) {
  std::string bytes = readText(file);
  bytes[at] = static_cast<char>(bytes[at] ^ 0x40);
  writeText(file, bytes);
}

}  // namespace

TEST_CASE("mesh, pose and weights blobs read back exactly", "[medium]") {
  Mesh2 mesh = makeBar(4);
  mesh.vertices = randomPose(mesh.vertices.rows(), 1);
  mesh.triangles(0, 0) = std::numeric_limits<int>::max();  // the whole int32 range survives
  const Mesh2 back = decodeMeshBlob(encodeMeshBlob(mesh));
  CHECK(back.vertices == mesh.vertices);
  CHECK(back.triangles == mesh.triangles);

  const Eigen::MatrixX2d pose = randomPose(37, 2);
  CHECK(decodePoseBlob(encodePoseBlob(pose), 37) == pose);

  const Eigen::MatrixXd weights = Eigen::MatrixXd::Random(23, 5);
  CHECK(decodeWeightsBlob(encodeWeightsBlob(weights), 23, 5) == weights);
  CHECK(decodeWeightsBlob(encodeWeightsBlob(Eigen::MatrixXd(4, 0)), 4, 0).cols() == 0);
  CHECK(decodeMeshBlob(encodeMeshBlob(Mesh2{})).vertices.rows() == 0);

  // Little-endian whatever the host: the header's row count in byte 8 on.
  const std::string bytes = encodePoseBlob(pose);
  CHECK(bytes.substr(0, 8) == "DFPOSE01");
  CHECK(static_cast<unsigned char>(bytes[8]) == 37);
  CHECK(bytes.size() == 24 + 37 * 16 + 8);
}

TEST_CASE("blobs that are cut short, damaged or of another size are refused", "[medium]") {
  const Eigen::MatrixX2d pose = randomPose(6, 3);
  const std::string bytes = encodePoseBlob(pose);
  for (std::size_t length = 0; length < bytes.size(); ++length)
    CHECK_THROWS(decodePoseBlob(bytes.substr(0, length), 6));
  for (std::size_t at = 0; at < bytes.size(); ++at) {
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x01);
    CHECK_THROWS(decodePoseBlob(damaged, 6));
  }
  CHECK_THROWS(decodePoseBlob(bytes, 7));
  CHECK_THROWS(decodeMeshBlob(bytes));  // another magic
  CHECK_THROWS(decodeWeightsBlob(encodeWeightsBlob(Eigen::MatrixXd::Ones(6, 2)), 6, 3));

  Eigen::MatrixX2d nan = pose;
  nan(2, 1) = std::nan("");
  CHECK_THROWS(decodePoseBlob(encodePoseBlob(nan), 6));
  Mesh2 mesh = makeBar(3);
  mesh.vertices(0, 0) = std::numeric_limits<double>::infinity();
  CHECK_THROWS(decodeMeshBlob(encodeMeshBlob(mesh)));

  // A header claiming more vertices than the bytes hold, sealed with a
  // valid checksum: refused by its sizes, never read past the end.
  std::string lying = encodeMeshBlob(makeBar(3));
  lying.resize(lying.size() - 8);
  putUint64(1ull << 60, lying.data() + 8);
  char trailer[8];
  putUint64(fnv1a64(lying), trailer);
  lying.append(trailer, 8);
  CHECK_THROWS_WITH(decodeMeshBlob(lying), Catch::Contains("too short"));
}

TEST_CASE("pins, handles and the weights' report read back from their text", "[medium]") {
  Handle bone;
  bone.type = HandleType::Bone;
  bone.vertices = {3, 1, 4};
  bone.restFrom = {0.1 + 0.2, -1.0 / 3.0};
  bone.restTo = {1e-300, 12345.678901234567};
  const std::vector<Handle> handles = decodeHandlesText(encodeHandlesText({bone}));
  REQUIRE(handles.size() == 1);
  CHECK(handles[0].type == HandleType::Bone);
  CHECK(handles[0].vertices == bone.vertices);
  CHECK(handles[0].restFrom == bone.restFrom);
  CHECK(handles[0].restTo == bone.restTo);

  CHECK(decodePinsText(encodePinsText(vertexPins({5, 0, 7}))) == vertexPins({5, 0, 7}));
  CHECK_THROWS(decodePinsText("[1.5]"));
  CHECK_THROWS(decodePinsText("{\"a\": 1}"));
  CHECK_THROWS(decodePinsText("[4294967296]"));

  proto::WeightsReport report{1.0 / 7.0, 42, false, 3.25};
  const proto::WeightsReport back = decodeWeightsReportText(encodeWeightsReportText(report));
  CHECK(back.kktResidual == report.kktResidual);
  CHECK(back.iterations == 42);
  CHECK_FALSE(back.converged);
  CHECK(back.milliseconds == 3.25);
}

TEST_CASE("point pins read back from their text, and vertex pins keep the earlier form",
          "[medium]") {
  const MeshPin point = MeshPin::inTriangle(4, {0.2, 0.3, 0.5});
  const std::vector<MeshPin> pins{point, MeshPin::atVertex(9)};
  const std::string text = encodePinsText(pins);
  CHECK(proto::parseJson(text) ==
        proto::parseJson(R"([{"triangle": 4, "barycentric": [0.2, 0.3, 0.5]}, 9])"));
  const std::vector<MeshPin> back = decodePinsText(text);
  CHECK(back == pins);  // the weights exactly, not only to a few digits
  REQUIRE(back.size() == 2);
  CHECK_FALSE(back[0].isVertex());
  CHECK(back[1].isVertex());

  // Pins written before point pins existed: a list of vertex indices.
  CHECK(decodePinsText("[3, 7]") == vertexPins({3, 7}));
  CHECK(encodePinsText(vertexPins({3, 7})) == "[3,7]");
  CHECK_THROWS(decodePinsText(R"([{"triangle": 4, "barycentric": [0.5, 0.5]}])"));
  CHECK_THROWS(decodePinsText(R"([{"barycentric": [0.2, 0.3, 0.5]}])"));
}

TEST_CASE("a pose write adds a pose part and the manifest, and leaves the mesh alone", "[medium]") {
  DataDir dir;
  std::map<std::string, std::size_t> written;  // file name → bytes
  FileMedium medium(dir.path, [&](const std::filesystem::path& path, const std::string& content) {
    written[path.filename().string()] += content.size();
    writeFileAtomically(path, content);
  });
  const Mesh2 mesh = makeGrid(60, 60, 0, 0, 1, 1);
  const std::string id = idOf(1);
  medium.insert(newSession(id, mesh));
  const std::filesystem::path meshFile = partFile(dir, id, "mesh-");
  struct stat before {};
  REQUIRE(::stat(meshFile.c_str(), &before) == 0);
  const std::size_t meshBytes = std::filesystem::file_size(meshFile);
  written.clear();

  const Eigen::MatrixX2d pose = randomPose(mesh.vertices.rows(), 4);
  SessionDelta delta;
  delta.pose = &pose;
  delta.poseFromDeform = true;
  REQUIRE(medium.write(id, 1, delta) == Medium::Outcome::Written);

  struct stat after {};
  REQUIRE(::stat(meshFile.c_str(), &after) == 0);
  CHECK(after.st_ino == before.st_ino);
  CHECK(after.st_mtim.tv_sec == before.st_mtim.tv_sec);
  CHECK(after.st_mtim.tv_nsec == before.st_mtim.tv_nsec);
  std::set<std::string> names;
  std::size_t bytes = 0;
  for (const auto& [name, size] : written) {
    names.insert(name.substr(0, 5));
    bytes += size;
  }
  // The pose part and the manifest (and the used marker's empty file at most).
  CHECK(written.count("session.json") == 1);
  CHECK(names.count("mesh-") == 0);
  CHECK(bytes <= encodePoseBlob(pose).size() + written["session.json"]);
  // A pose is 16 bytes a vertex, the mesh about 40 (its triangles too).
  CHECK(bytes < meshBytes / 2);
  // A write of pins alone writes the small manifest only.
  written.clear();
  const std::vector<int> pins{0, 5, 9};
  REQUIRE(writePins(medium, id, 2, pins) == Medium::Outcome::Written);
  std::size_t pinBytes = 0;
  for (const auto& [name, size] : written) pinBytes += size;
  CHECK(pinBytes < meshBytes / 4);

  // The replaced pose's part is removed with the write that replaces it.
  const std::filesystem::path firstPose = partFile(dir, id, "pose-");
  const Eigen::MatrixX2d second = randomPose(mesh.vertices.rows(), 5);
  delta.pose = &second;
  REQUIRE(medium.write(id, 3, delta) == Medium::Outcome::Written);
  CHECK_FALSE(std::filesystem::exists(firstPose));
  const auto stored = medium.read(id);
  REQUIRE(stored);
  CHECK(stored->version == 4);
  CHECK(stored->pose == second);
  CHECK(stored->pins == vertexPins(pins));
  CHECK(stored->mesh.vertices == mesh.vertices);
}

TEST_CASE("a write from a stale version changes nothing on disk", "[medium]") {
  DataDir dir;
  FileMedium medium(dir.path);
  const Mesh2 mesh = makeBar(3);
  const std::string id = idOf(2);
  medium.insert(newSession(id, mesh));
  REQUIRE(writePins(medium, id, 1, {1}) == Medium::Outcome::Written);
  const auto before = snapshot(dir.path);
  const Eigen::MatrixX2d pose = randomPose(mesh.vertices.rows(), 6);
  SessionDelta stale;
  stale.pose = &pose;
  CHECK(medium.write(id, 1, stale) == Medium::Outcome::Superseded);
  CHECK(medium.write(id, 7, stale) == Medium::Outcome::Superseded);
  CHECK(snapshot(dir.path) == before);
  CHECK(medium.read(id)->version == 2);
}

TEST_CASE("two media on one directory: one write wins per version and none is lost", "[medium]") {
  DataDir dir;
  FileMedium first(dir.path), second(dir.path);
  const Mesh2 mesh = makeBar(3);
  const std::string id = idOf(3);
  first.insert(newSession(id, mesh));

  constexpr int kThreads = 4, kWins = 6;
  std::mutex mutex;
  std::map<std::uint64_t, int> winners;  // version written from → wins
  std::set<std::string> won;             // the stored poses the winners added
  std::atomic<int> superseded{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      FileMedium& medium = t % 2 ? second : first;
      for (int wins = 0, attempt = 0; wins < kWins && attempt < 500; ++attempt) {
        const std::optional<StoredSession> stored = medium.read(id);
        REQUIRE(stored);
        const std::string name = "t" + std::to_string(t) + "-" + std::to_string(wins);
        const Eigen::MatrixX2d pose = randomPose(mesh.vertices.rows(), 100 * t + attempt);
        SessionDelta delta;
        delta.pose = &pose;  // a new pose part each time, the old one collected
        delta.poses[name] = &pose;
        const Medium::Outcome outcome = medium.write(id, stored->version, delta);
        REQUIRE(outcome != Medium::Outcome::Gone);
        if (outcome == Medium::Outcome::Superseded) {
          ++superseded;
          continue;
        }
        std::lock_guard lock(mutex);
        ++winners[stored->version];
        won.insert(name);
        ++wins;
      }
    });
  for (std::thread& thread : threads) thread.join();

  REQUIRE(won.size() == kThreads * kWins);
  for (const auto& [version, wins] : winners) CHECK(wins == 1);
  const std::optional<StoredSession> stored = FileMedium(dir.path).read(id);
  REQUIRE(stored);
  CHECK(stored->version == 1 + kThreads * kWins);
  CHECK(stored->damage.empty());
  std::set<std::string> names;
  for (const auto& [name, pose] : stored->poses) names.insert(name);
  CHECK(names == won);  // every winner's pose is there: no write was lost
  INFO("superseded writes: " << superseded.load());
}

TEST_CASE("a removed session is gone for every medium and after a restart", "[medium]") {
  SharedDirectory shared;
  auto& [dir, medium, other, mesh] = shared;
  const std::string id = idOf(4);
  medium.insert(newSession(id, mesh));
  REQUIRE(other.read(id));
  CHECK_FALSE(other.changedSince(id, 1));
  CHECK(medium.remove(id));
  CHECK(other.changedSince(id, 1));
  CHECK(writePins(other, id, 1, {2}) == Medium::Outcome::Gone);
  CHECK_FALSE(std::filesystem::exists(dir.shapes() / id));
  CHECK_FALSE(medium.remove(id));
  FileMedium restarted(dir.path);
  CHECK_FALSE(restarted.read(id));
  CHECK(restarted.count() == 0);
  CHECK(restarted.list(10, "").sessions.empty());
  CHECK(std::filesystem::is_empty(dir.shapes()));  // no hidden leftovers
}

TEST_CASE("a session FileStore wrote is converted with all of its parts", "[medium]") {
  DataDir dir;
  std::filesystem::create_directories(dir.shapes());
  Mesh2 mesh = makeBar(3);
  validateMesh(mesh);
  const Eigen::Index rows = mesh.vertices.rows();
  const Eigen::MatrixX2d pose = randomPose(rows, 7), stored = randomPose(rows, 8);
  Handle handle;
  handle.vertices = {0};
  handle.restFrom = handle.restTo = mesh.vertices.row(0).transpose();
  const Eigen::MatrixXd weights = Eigen::MatrixXd::Ones(rows, 1);
  const std::string weightsFile = encodeWeightsFile(weights);
  const std::string image = "not really a picture, kept as it came";
  const WeightsRecord weightsRecord{checksumOf(weightsFile), {1e-9, 17, true, 2.5}};
  const ImageRecord imageRecord{checksumOf(image), 3, 2};
  const std::map<std::string, std::shared_ptr<const Eigen::MatrixX2d>> poses{
      {"wave", std::make_shared<const Eigen::MatrixX2d>(stored)}};
  const auto writeLegacy = [&](const std::string& id, const std::string& weightsBytes) {
    writeText(dir.shapes() / (id + ".json"),
              encodeSessionFile(id, "legacy", mesh, vertexPins({0, 4}), pose, true, {handle},
                                &weightsRecord, &imageRecord, &poses));
    writeText(dir.shapes() / (id + ".weights"), weightsBytes);
    writeText(dir.shapes() / (id + ".image"), image);
  };
  const std::string id = idOf(5), mismatched = idOf(6), deleted = idOf(7), broken = idOf(8);
  writeLegacy(id, weightsFile);
  writeLegacy(mismatched, encodeWeightsFile(weights * 0.5));
  writeLegacy(deleted, weightsFile);
  writeText(dir.shapes() / (deleted + ".deleted"), "");
  writeText(dir.shapes() / (broken + ".json"), "{\"format\": \"deform-session\"");

  FileMedium medium(dir.path);
  CHECK(medium.count() == 3);
  const std::optional<StoredSession> session = medium.read(id);
  REQUIRE(session);
  CHECK(session->version == 1);
  CHECK(session->summary.name == "legacy");
  CHECK(session->summary.vertexCount == rows);
  CHECK(session->mesh.vertices == mesh.vertices);
  CHECK(session->mesh.triangles == mesh.triangles);
  CHECK(session->pins == vertexPins({0, 4}));
  CHECK(session->pose == pose);
  CHECK(session->poseFromDeform);
  REQUIRE(session->handles.size() == 1);
  CHECK(session->handles[0].vertices == handle.vertices);
  REQUIRE(session->weights);
  CHECK(session->weights->weights == weights);
  CHECK(session->weights->report.iterations == 17);
  REQUIRE(session->poses.count("wave") == 1);
  CHECK(session->poses.at("wave") == stored);
  CHECK(session->image == image);
  CHECK(session->damage.empty());
  CHECK(std::filesystem::is_directory(dir.shapes() / id));
  for (const char* extension : {".json", ".weights", ".image"})
    CHECK_FALSE(std::filesystem::exists(dir.shapes() / (id + extension)));
  // Converted once: another medium reads the directory.
  const std::optional<StoredSession> again = FileMedium(dir.path).read(id);
  REQUIRE(again);
  CHECK(again->poses.at("wave") == stored);
  CHECK(again->weights->weights == weights);

  const std::optional<StoredSession> dropped = medium.read(mismatched);
  REQUIRE(dropped);
  CHECK_FALSE(dropped->weights);
  REQUIRE(dropped->damage.size() == 1);
  CHECK_THAT(dropped->damage[0], Catch::Contains("weights"));
  CHECK(dropped->handles.size() == 1);

  CHECK_FALSE(medium.read(deleted));
  CHECK_THROWS_AS(medium.read(broken), DamagedSession);
  CHECK(std::filesystem::exists(dir.path / "quarantine" / (broken + ".json")));
  CHECK_FALSE(medium.read(broken));
  const SummaryPage page = medium.list(10, "");
  REQUIRE(page.sessions.size() == 2);
  CHECK(page.sessions[0].id == id);
  CHECK(page.sessions[1].id == mismatched);
}

TEST_CASE("a session whose manifest or mesh is damaged is set aside", "[medium]") {
  DataDir dir;
  const Mesh2 mesh = makeBar(3);
  const std::string manifest = idOf(9), meshDamaged = idOf(10), poseDamaged = idOf(11);
  {
    FileMedium medium(dir.path);
    for (const std::string& id : {manifest, meshDamaged, poseDamaged})
      medium.insert(newSession(id, mesh));
    const Eigen::MatrixX2d pose = randomPose(mesh.vertices.rows(), 9);
    SessionDelta delta;
    delta.pose = &pose;
    REQUIRE(medium.write(poseDamaged, 1, delta) == Medium::Outcome::Written);
  }
  writeText(dir.shapes() / manifest / "session.json", "{\"format\": ");
  flipByte(partFile(dir, meshDamaged, "mesh-"), 40);
  flipByte(partFile(dir, poseDamaged, "pose-"), 40);

  FileMedium medium(dir.path);  // reads nothing yet: nothing is moved
  CHECK(std::filesystem::exists(dir.shapes() / manifest));
  for (const std::string& id : {manifest, meshDamaged}) {
    CHECK_THROWS_AS(medium.read(id), DamagedSession);
    CHECK_FALSE(std::filesystem::exists(dir.shapes() / id));
    CHECK_FALSE(medium.read(id));
  }
  std::size_t quarantined = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path / "quarantine")) {
    const std::string name = entry.path().filename().string();
    quarantined += name.rfind(manifest, 0) == 0 || name.rfind(meshDamaged, 0) == 0;
  }
  CHECK(quarantined == 2);

  const std::optional<StoredSession> session = medium.read(poseDamaged);
  REQUIRE(session);
  CHECK(session->pose.rows() == 0);
  REQUIRE(session->damage.size() == 1);
  CHECK_THAT(session->damage[0], Catch::Contains("pose"));
}

TEST_CASE("a full disk fails the write and changes nothing", "[medium]") {
  DataDir dir;
  bool full = false;
  FileMedium medium(dir.path, [&](const std::filesystem::path& path, const std::string& content) {
    if (full) throw StorageError("cannot write " + path.string() + ": disk full", ENOSPC);
    writeFileAtomically(path, content);
  });
  const Mesh2 mesh = makeBar(3);
  const std::string id = idOf(12);
  medium.insert(newSession(id, mesh));
  const auto before = snapshot(dir.path);

  full = true;
  try {
    medium.insert(newSession(idOf(13), mesh));
    FAIL("the insert did not fail");
  } catch (const StorageError& e) {
    CHECK(e.error == ENOSPC);
  }
  const Eigen::MatrixX2d pose = randomPose(mesh.vertices.rows(), 10);
  const std::vector<MeshPin> pins = vertexPins({3});
  SessionDelta delta;
  delta.pose = &pose;
  delta.pins = &pins;
  CHECK_THROWS_AS(medium.write(id, 1, delta), StorageError);
  CHECK(snapshot(dir.path) == before);
  std::set<std::string> entries;
  for (const auto& entry : std::filesystem::directory_iterator(dir.shapes()))
    entries.insert(entry.path().filename().string());
  CHECK(entries == std::set<std::string>{id});

  full = false;
  const std::optional<StoredSession> stored = medium.read(id);
  REQUIRE(stored);
  CHECK(stored->version == 1);
  CHECK(stored->pins.empty());
  CHECK(medium.write(id, 1, delta) == Medium::Outcome::Written);
}

TEST_CASE("changedSince is one stat against what the medium last read or wrote", "[medium]") {
  SharedDirectory shared;
  auto& [dir, medium, other, mesh] = shared;
  const std::string id = idOf(14);
  medium.insert(newSession(id, mesh));
  CHECK_FALSE(medium.changedSince(id, 1));
  CHECK(medium.changedSince(id, 2));
  // Never read by it: the manifest's revision decides.
  CHECK_FALSE(other.changedSince(id, 1));
  CHECK(other.changedSince(id, 2));
  REQUIRE(other.read(id));
  CHECK_FALSE(other.changedSince(id, 1));
  REQUIRE(writePins(other, id, 1, {1}) == Medium::Outcome::Written);
  CHECK(medium.changedSince(id, 1));
  CHECK_FALSE(other.changedSince(id, 2));
  medium.touch(id);  // marks use, not a change
  CHECK_FALSE(other.changedSince(id, 2));
}

TEST_CASE("expiry removes idle sessions but kept ones, by their used marker", "[medium]") {
  DataDir dir;
  FileMedium medium(dir.path);
  const Mesh2 mesh = makeBar(3);
  const std::string idle = idOf(15), kept = idOf(16), used = idOf(17);
  medium.insert(newSession(idle, mesh));
  medium.insert(newSession(kept, mesh, true));
  medium.insert(newSession(used, mesh));
  const auto old = std::filesystem::file_time_type::clock::now() - std::chrono::hours(2);
  for (const std::string& id : {idle, kept, used})
    std::filesystem::last_write_time(dir.shapes() / id / "used", old);
  medium.touch(used);
  CHECK(medium.expire(std::chrono::hours(1)) == std::vector<std::string>{idle});
  CHECK_FALSE(medium.read(idle));
  CHECK(medium.read(kept)->keep);
  CHECK(medium.count() == 2);
}

TEST_CASE("claims agree on one value and leases on one owner", "[medium]") {
  DataDir dir;
  FileMedium first(dir.path), second(dir.path);
  CHECK(first.claim("key/of sessions", "a") == "a");
  CHECK(second.claim("key/of sessions", "b") == "a");
  CHECK(second.claim("key/of sessions", "") == "a");
  CHECK(second.claim("key/of sessions", "c", "a") == "c");
  CHECK(first.claim("other", "") == "");
  CHECK(first.lease("flusher", "one", std::chrono::seconds(60)));
  CHECK_FALSE(second.lease("flusher", "two", std::chrono::seconds(60)));
  second.release("flusher", "two");  // not its lease: no effect
  CHECK_FALSE(second.lease("flusher", "two", std::chrono::seconds(60)));
  first.release("flusher", "one");
  CHECK(second.lease("flusher", "two", std::chrono::seconds(60)));
}

#include "server/store/pg_medium.h"

#include <libpq-fe.h>
#include <poll.h>
#include <spdlog/spdlog.h>

#include <cerrno>

#include "server/session_file.h"
#include "server/store/blob.h"
#include "server/store/part_text.h"

namespace deform::server {
namespace {

using pg::Params;
using pg::Result;

constexpr int kSchemaVersion = 1;
/// pg_advisory_xact_lock's key for the schema's creation ("deform").
constexpr const char* kSchemaLock = "SELECT pg_advisory_xact_lock(110386673054317)";
/// Ids remembered by changedSince; beyond that the memory is cleared, which
/// only costs a query per id asked again.
constexpr std::size_t kMaxKnown = 1 << 16;
/// How often the listener looks whether it is asked to stop.
constexpr int kPollMilliseconds = 200;
constexpr std::chrono::milliseconds kReconnectDelay{500};

// Ids are compared bytewise (COLLATE "C"), so a listing pages in the same
// order as std::string's.
constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS sessions (
  id text COLLATE "C" PRIMARY KEY,
  version bigint NOT NULL,
  name text NOT NULL,
  vertex_count int,
  triangle_count int,
  components int,
  keep boolean NOT NULL DEFAULT false,
  used_at timestamptz NOT NULL,
  mesh bytea NOT NULL,
  image bytea,
  pins text NOT NULL DEFAULT '[]',
  pose bytea,
  pose_from_deform boolean NOT NULL DEFAULT false,
  handles text NOT NULL DEFAULT '[]',
  weights bytea,
  weights_report text);
CREATE INDEX IF NOT EXISTS sessions_used_at ON sessions (used_at);
CREATE TABLE IF NOT EXISTS session_poses (
  session_id text COLLATE "C" REFERENCES sessions (id) ON DELETE CASCADE,
  name text,
  pose bytea NOT NULL,
  PRIMARY KEY (session_id, name));
CREATE TABLE IF NOT EXISTS settings (key text PRIMARY KEY, value text NOT NULL);
CREATE TABLE IF NOT EXISTS leases (
  key text PRIMARY KEY, owner text NOT NULL, expires_at timestamptz NOT NULL);
CREATE TABLE IF NOT EXISTS schema_version (version int);
INSERT INTO schema_version SELECT 1 WHERE NOT EXISTS (SELECT 1 FROM schema_version);
)sql";

/// The columns read() decodes, in this order.
constexpr const char* kReadSession =
    "SELECT version, name, vertex_count, triangle_count, components, keep, mesh, image, pins, "
    "pose, pose_from_deform, handles, weights, weights_report FROM sessions WHERE id = $1";

pg::ConnectOptions connectOptionsOf(const PgOptions& options) {
  return {options.url, options.connectTimeout, options.statementTimeout};
}

std::string secondsText(std::chrono::seconds seconds) { return std::to_string(seconds.count()); }

/// Decodes a session's row (kReadSession) and its stored poses.
/// @throws DamagedSession when anything but the pose, weights and stored
///         poses does not read back
StoredSession decodeSession(const std::string& id, const Result& row, const Result& poses) {
  StoredSession session;
  session.version = static_cast<std::uint64_t>(row.integer(0, 0));
  session.summary = {id, std::string(row.bytes(0, 1)), static_cast<int>(row.integer(0, 2)),
                     static_cast<int>(row.integer(0, 3)), static_cast<int>(row.integer(0, 4))};
  session.keep = row.boolean(0, 5);
  try {
    session.mesh = decodeMeshBlob(row.bytes(0, 6));
    session.pins = decodePinsText(row.bytes(0, 8));
    session.handles = decodeHandlesText(row.bytes(0, 11));
  } catch (const std::exception& e) {
    throw DamagedSession("session " + id + " does not read back: " + e.what());
  }
  session.image = std::string(row.bytes(0, 7));
  const Eigen::Index rows = session.mesh.vertices.rows();
  if (!row.isNull(0, 9)) {
    try {
      session.pose = decodePoseBlob(row.bytes(0, 9), rows);
      session.poseFromDeform = row.boolean(0, 10);
    } catch (const std::exception& e) {
      session.damage.push_back(std::string("the pose (") + e.what() + ")");
    }
  }
  if (!row.isNull(0, 12)) {
    try {
      StoredWeights weights;
      weights.weights = decodeWeightsBlob(row.bytes(0, 12), rows,
                                          static_cast<Eigen::Index>(session.handles.size()));
      if (!row.isNull(0, 13)) weights.report = decodeWeightsReportText(row.bytes(0, 13));
      session.weights = std::move(weights);
    } catch (const std::exception& e) {
      session.damage.push_back(std::string("the weights (") + e.what() + ")");
    }
  }
  for (int i = 0; i < poses.rows(); ++i) {
    const std::string name(poses.bytes(i, 0));
    try {
      session.poses[name] = decodePoseBlob(poses.bytes(i, 1), rows);
    } catch (const std::exception& e) {
      session.damage.push_back("stored pose \"" + name + "\" (" + e.what() + ")");
      session.damagedPoses.push_back(name);
    }
  }
  return session;
}

/// The SET list and parameters of a write's UPDATE ($1 id, $2 version).
std::string assignmentsOf(const SessionDelta& delta, Params& params) {
  std::string set = "version = version + 1, used_at = now()";
  const auto assign = [&](const char* column) {
    set += std::string(", ") + column + " = $" + std::to_string(params.size());
  };
  if (delta.pins) {
    params.text(encodePinsText(*delta.pins));
    assign("pins");
  }
  if (delta.pose) {
    params.bytes(encodePoseBlob(*delta.pose));
    assign("pose");
    params.boolean(delta.poseFromDeform);
    assign("pose_from_deform");
  }
  if (delta.handles) {
    params.text(encodeHandlesText(*delta.handles));
    assign("handles");
  }
  if (delta.handles || delta.weightsOnly) {
    if (delta.weights) {
      params.bytes(encodeWeightsBlob(delta.weights->weights));
      assign("weights");
      params.text(encodeWeightsReportText(delta.weights->report));
      assign("weights_report");
    } else {
      set += ", weights = NULL, weights_report = NULL";
    }
  }
  return set;
}

}  // namespace

PgMedium::PgMedium(PgOptions options)
    : connect_(connectOptionsOf(options)), pool_(connect_, options.connections) {
  createSchema();
  listener_ = std::thread([this] { listen(); });
}

PgMedium::~PgMedium() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  stopped_.notify_all();
  if (listener_.joinable()) listener_.join();
}

void PgMedium::createSchema() {
  auto conn = pool_.acquire();
  // Several replicas may start at once: CREATE TABLE IF NOT EXISTS is not
  // safe against a concurrent one, the lock makes them take turns.
  pg::Transaction transaction(*conn);
  conn->run(kSchemaLock);
  conn->run(kSchema);
  const Result stored = conn->exec("SELECT max(version) FROM schema_version");
  const std::int64_t version = stored.rows() ? stored.integer(0, 0) : 0;
  if (version > kSchemaVersion)
    throw StorageError("PostgreSQL: the database's schema version " + std::to_string(version) +
                           " is newer than this server's " + std::to_string(kSchemaVersion),
                       EIO);
  transaction.commit();
}

// The listener ----------------------------------------------------------------

void PgMedium::listen() {
  bool warned = false;
  while (true) {
    pg_conn* conn = nullptr;
    try {
      conn = pg::connect(connect_);
      PGresult* result = PQexec(conn, "LISTEN deform_session");
      const bool ok = result && PQresultStatus(result) == PGRES_COMMAND_OK;
      PQclear(result);
      if (!ok)
        throw StorageError("PostgreSQL: LISTEN failed: " + pg::oneLine(PQerrorMessage(conn)), EIO);
    } catch (const StorageError& e) {
      if (conn) PQfinish(conn);
      conn = nullptr;
      if (!warned) spdlog::warn("not notified of other replicas' writes: {}", e.what());
      warned = true;
    }
    if (conn) {
      if (warned) spdlog::info("notified of other replicas' writes again");
      warned = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++epoch_;
        known_.clear();
        verified_.clear();
        listening_ = true;
      }
      receive(conn);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        listening_ = false;
      }
      PQfinish(conn);
    }
    // Also after a connection that broke: a server that keeps dropping
    // connections is not met with a busy loop.
    std::unique_lock<std::mutex> lock(mutex_);
    if (stopped_.wait_for(lock, kReconnectDelay, [&] { return stop_; })) return;
  }
}

void PgMedium::receive(pg_conn* conn) {
  pollfd descriptor{PQsocket(conn), POLLIN, 0};
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) return;
    }
    descriptor.revents = 0;
    const int ready = ::poll(&descriptor, 1, kPollMilliseconds);
    if (ready < 0 && errno != EINTR) return;
    if (ready > 0 && !PQconsumeInput(conn)) {
      spdlog::warn("PostgreSQL: the notification connection broke: {}",
                   pg::oneLine(PQerrorMessage(conn)));
      return;
    }
    while (PGnotify* notification = PQnotifies(conn)) {
      const std::string payload = notification->extra ? notification->extra : "";
      PQfreemem(notification);
      const std::size_t space = payload.rfind(' ');
      if (space == std::string::npos) continue;
      std::uint64_t version = 0;
      try {
        version = std::stoull(payload.substr(space + 1));
      } catch (const std::exception&) {
        continue;
      }
      std::lock_guard<std::mutex> lock(mutex_);
      note(payload.substr(0, space), version);
    }
    if (PQstatus(conn) != CONNECTION_OK) return;
  }
}

void PgMedium::note(const std::string& id, std::uint64_t version) {
  if (known_.size() >= kMaxKnown || verified_.size() >= kMaxKnown) {
    known_.clear();
    verified_.clear();
  }
  // Versions only grow while a session lives, and a removed one stays gone.
  const auto [entry, added] = known_.try_emplace(id, version);
  if (!added && entry->second != 0 && (version == 0 || version > entry->second))
    entry->second = version;
}

void PgMedium::learn(const std::string& id, std::uint64_t version, std::uint64_t epoch) {
  std::lock_guard<std::mutex> lock(mutex_);
  // Known for good only when the listener was connected all along since
  // before `version` was read: every later write is then notified.
  if (epoch == 0 || !listening_ || epoch_ != epoch) return;
  note(id, version);
  verified_.insert(id);
}

std::uint64_t PgMedium::listeningEpoch() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return listening_ ? epoch_ : 0;
}

bool PgMedium::listening() const { return listeningEpoch() != 0; }

bool PgMedium::changedSince(const std::string& id, std::uint64_t version) {
  const auto answer = [&](std::uint64_t latest) {
    // A changed session is read again; its entry is made anew then.
    const bool changed = latest != version;
    if (changed) {
      known_.erase(id);
      verified_.erase(id);
    }
    return changed;
  };
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto entry = known_.find(id);
    if (listening_ && entry != known_.end() && verified_.count(id)) return answer(entry->second);
  }
  const std::uint64_t epoch = listeningEpoch();
  ++versionQueries_;
  std::uint64_t stored = 0;
  {
    auto conn = pool_.acquire();
    const Result row = conn->exec("SELECT version FROM sessions WHERE id = $1", Params().text(id));
    if (row.rows() > 0) stored = static_cast<std::uint64_t>(row.integer(0, 0));
  }
  learn(id, stored, epoch);
  std::lock_guard<std::mutex> lock(mutex_);
  const auto entry = known_.find(id);
  return answer(entry != known_.end() && verified_.count(id) ? entry->second : stored);
}

// Sessions --------------------------------------------------------------------

void PgMedium::insert(const NewSession& session) {
  Params params;
  params.text(session.summary.id)
      .text(session.summary.name)
      .number(session.summary.vertexCount)
      .number(session.summary.triangleCount)
      .number(session.summary.components)
      .boolean(session.keep)
      .bytes(encodeMeshBlob(*session.mesh));
  if (session.image.empty())
    params.null();
  else
    params.bytes(std::string(session.image));
  const std::uint64_t epoch = listeningEpoch();
  {
    auto conn = pool_.acquire();
    conn->exec(
        "INSERT INTO sessions (id, version, name, vertex_count, triangle_count, components, keep, "
        "used_at, mesh, image) VALUES ($1, 1, $2, $3, $4, $5, $6, now(), $7, $8) "
        "RETURNING pg_notify('deform_session', id || ' 1')",
        params);
  }
  learn(session.summary.id, 1, epoch);
}

std::optional<StoredSession> PgMedium::read(const std::string& id) {
  const std::uint64_t epoch = listeningEpoch();
  std::optional<Result> row, poses;
  {
    auto conn = pool_.acquire();
    // One snapshot for the row and its poses: never two versions mixed.
    pg::Transaction transaction(*conn, "BEGIN ISOLATION LEVEL REPEATABLE READ READ ONLY");
    row.emplace(conn->exec(kReadSession, Params().text(id)));
    if (row->rows() == 0) return std::nullopt;
    poses.emplace(conn->exec("SELECT name, pose FROM session_poses WHERE session_id = $1",
                             Params().text(id)));
    transaction.commit();
  }
  StoredSession session = decodeSession(id, *row, *poses);
  learn(id, session.version, epoch);
  return session;
}

Medium::Outcome PgMedium::write(const std::string& id, std::uint64_t version,
                                const SessionDelta& delta) {
  Params params;
  params.text(id).number(static_cast<std::int64_t>(version));
  const std::string sql = "UPDATE sessions SET " + assignmentsOf(delta, params) +
                          " WHERE id = $1 AND version = $2 RETURNING version, "
                          "pg_notify('deform_session', id || ' ' || version)";
  const std::uint64_t epoch = listeningEpoch();
  std::uint64_t written = 0;
  {
    auto conn = pool_.acquire();
    pg::Transaction transaction(*conn);
    const Result updated = conn->exec(sql.c_str(), params);
    if (updated.rows() == 0) {
      const Result exists = conn->exec("SELECT 1 FROM sessions WHERE id = $1", Params().text(id));
      return exists.rows() > 0 ? Outcome::Superseded : Outcome::Gone;
    }
    written = static_cast<std::uint64_t>(updated.integer(0, 0));
    for (const auto& [name, pose] : delta.poses) {
      if (pose)
        conn->exec(
            "INSERT INTO session_poses (session_id, name, pose) VALUES ($1, $2, $3) "
            "ON CONFLICT (session_id, name) DO UPDATE SET pose = excluded.pose",
            Params().text(id).text(name).bytes(encodePoseBlob(*pose)));
      else
        conn->exec("DELETE FROM session_poses WHERE session_id = $1 AND name = $2",
                   Params().text(id).text(name));
    }
    transaction.commit();
  }
  learn(id, written, epoch);
  return Outcome::Written;
}

bool PgMedium::remove(const std::string& id) {
  const std::uint64_t epoch = listeningEpoch();
  bool removed = false;
  {
    auto conn = pool_.acquire();
    removed = conn->exec(
                      "DELETE FROM sessions WHERE id = $1 "
                      "RETURNING pg_notify('deform_session', id || ' 0')",
                      Params().text(id))
                  .rows() > 0;
  }
  learn(id, 0, epoch);
  return removed;
}

void PgMedium::touch(const std::string& id) {
  pool_.acquire()->exec("UPDATE sessions SET used_at = now() WHERE id = $1", Params().text(id));
}

std::vector<std::string> PgMedium::expire(std::chrono::seconds idle) {
  const std::uint64_t epoch = listeningEpoch();
  std::vector<std::string> ids;
  {
    const Result gone = pool_.acquire()->exec(
        "WITH gone AS (DELETE FROM sessions WHERE NOT keep AND "
        "used_at < now() - make_interval(secs => $1) RETURNING id) "
        "SELECT id, pg_notify('deform_session', id || ' 0') FROM gone",
        Params().text(secondsText(idle)));
    for (int i = 0; i < gone.rows(); ++i) ids.emplace_back(gone.bytes(i, 0));
  }
  for (const std::string& id : ids) learn(id, 0, epoch);
  return ids;
}

SummaryPage PgMedium::list(std::size_t limit, const std::string& after) {
  // One more than asked tells whether there is a next page.
  const Result rows = pool_.acquire()->exec(
      "SELECT id, name, vertex_count, triangle_count, components FROM sessions "
      "WHERE id > $1 ORDER BY id LIMIT $2",
      Params().text(after).number(static_cast<std::int64_t>(limit) + 1));
  SummaryPage page;
  for (int i = 0; i < rows.rows() && page.sessions.size() < limit; ++i)
    page.sessions.push_back({std::string(rows.bytes(i, 0)), std::string(rows.bytes(i, 1)),
                             static_cast<int>(rows.integer(i, 2)),
                             static_cast<int>(rows.integer(i, 3)),
                             static_cast<int>(rows.integer(i, 4))});
  if (static_cast<std::size_t>(rows.rows()) > limit && !page.sessions.empty())
    page.next = page.sessions.back().id;
  return page;
}

std::size_t PgMedium::count() {
  const Result rows = pool_.acquire()->exec("SELECT count(*) FROM sessions");
  return static_cast<std::size_t>(rows.integer(0, 0));
}

// Settings and leases ---------------------------------------------------------

std::string PgMedium::claim(const std::string& key, const std::string& value,
                            const std::string& expected) {
  auto conn = pool_.acquire();
  // Two statements, so that the SELECT sees a concurrent claim that won.
  if (!value.empty())
    conn->exec(
        "INSERT INTO settings (key, value) VALUES ($1, $2) ON CONFLICT (key) DO UPDATE "
        "SET value = excluded.value WHERE $3 <> '' AND settings.value = $3",
        Params().text(key).text(value).text(expected));
  const Result stored = conn->exec("SELECT value FROM settings WHERE key = $1", Params().text(key));
  return stored.rows() > 0 ? std::string(stored.bytes(0, 0)) : std::string();
}

bool PgMedium::lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) {
  return pool_.acquire()
             ->exec(
                 "INSERT INTO leases (key, owner, expires_at) "
                 "VALUES ($1, $2, now() + make_interval(secs => $3)) "
                 "ON CONFLICT (key) DO UPDATE SET owner = excluded.owner, "
                 "expires_at = excluded.expires_at "
                 "WHERE leases.owner = excluded.owner OR leases.expires_at < now() "
                 "RETURNING owner",
                 Params().text(key).text(owner).text(secondsText(ttl)))
             .rows() > 0;
}

void PgMedium::release(const std::string& key, const std::string& owner) {
  pool_.acquire()->exec("DELETE FROM leases WHERE key = $1 AND owner = $2",
                        Params().text(key).text(owner));
}

}  // namespace deform::server

#pragma once
/// Sessions kept in a PostgreSQL database, shared by every replica that
/// uses it. Tables (in the connection's default schema, made on start):
///
///   sessions        one row per session: its summary, version, used_at,
///                   keep, and its parts (mesh, image, pose, weights as bytea
///                   in blob.h's form; pins, handles and the weights' report
///                   as part_text.h's text)
///   session_poses   the stored poses, (session_id, name) → pose
///   settings        claim()'s values
///   leases          lease()'s holders and when they run out
///   schema_version  the tables' version
///
/// A write updates only the columns its delta names (PostgreSQL keeps an
/// unchanged column's stored value, so a pose write does not rewrite the
/// mesh) and notifies channel `deform_session` with "<id> <new version>"
/// ("<id> 0" when removed or expired). A thread listening on it lets
/// changedSince answer without a query.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include "server/store/medium.h"
#include "server/store/pg_connection.h"

namespace deform::server {

struct PgOptions {
  /// libpq connection URI or keyword string: postgres://user@host/db,
  /// postgresql:///db?host=/socket/dir&port=N, "host=... dbname=...".
  std::string url;
  /// Connections shared by the requests (the listener has one more).
  int connections = 4;
  /// How long making a connection may take.
  std::chrono::seconds connectTimeout{3};
  /// How long one statement may run.
  std::chrono::seconds statementTimeout{10};
};

class PgMedium final : public Medium {
 public:
  /// Connects, creates the tables if missing (safe when several replicas
  /// start at once) and starts listening for other replicas' writes.
  /// @throws StorageError when the database cannot be reached
  explicit PgMedium(PgOptions options);
  /// Stops the listener and closes the connections.
  ~PgMedium() override;
  PgMedium(const PgMedium&) = delete;
  PgMedium& operator=(const PgMedium&) = delete;

  void insert(const NewSession& session) override;
  std::optional<StoredSession> read(const std::string& id) override;
  Outcome write(const std::string& id, std::uint64_t version, const SessionDelta& delta) override;
  bool remove(const std::string& id) override;
  /// From the notifications received; one query for an id not seen since
  /// the listener (re)connected, or while it is disconnected.
  bool changedSince(const std::string& id, std::uint64_t version) override;
  void touch(const std::string& id) override;
  std::vector<std::string> expire(std::chrono::seconds idle) override;
  SummaryPage list(std::size_t limit, const std::string& after) override;
  std::size_t count() override;
  std::string claim(const std::string& key, const std::string& value,
                    const std::string& expected = "") override;
  bool lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) override;
  void release(const std::string& key, const std::string& owner) override;

  /// How many times changedSince queried the database (for tests and metrics).
  std::uint64_t versionQueries() const { return versionQueries_.load(); }
  /// Whether the listener is connected and listening now.
  bool listening() const;

 private:
  void createSchema();
  void listen();
  /// Notifications until the connection breaks or stop is asked.
  void receive(pg_conn* conn);
  /// Records that `id` is at `version` (0: gone) as of now; `epoch` is the
  /// listener's epoch from before the version was read, so that it counts
  /// as known only when no notification can have been missed since.
  void learn(const std::string& id, std::uint64_t version, std::uint64_t epoch);
  /// Merges a version into known_ (mutex_ held).
  void note(const std::string& id, std::uint64_t version);
  /// The listener's epoch when it is listening; 0 when it is not.
  std::uint64_t listeningEpoch() const;

  pg::ConnectOptions connect_;
  pg::Pool pool_;
  std::atomic<std::uint64_t> versionQueries_{0};

  mutable std::mutex mutex_;
  std::condition_variable stopped_;
  bool stop_ = false;
  /// One more every time the listener (re)connects; `known_` and
  /// `verified_` hold for the current epoch only.
  std::uint64_t epoch_ = 0;
  bool listening_ = false;
  /// The latest version known per id (0: gone), from notifications and
  /// queries since the listener connected.
  std::unordered_map<std::string, std::uint64_t> known_;
  /// The ids whose entry in known_ is complete: read from the database (or
  /// written here) while the listener was connected.
  std::unordered_set<std::string> verified_;
  std::thread listener_;
};

}  // namespace deform::server

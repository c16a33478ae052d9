#pragma once
/// A PostgreSQL database of a benchmark run's own: created on a given server,
/// or on a throwaway one started with tests/postgres/pg-server.sh, and
/// dropped (the server stopped) when the run ends.

#include <cstdint>
#include <filesystem>
#include <string>

struct pg_conn;

namespace deform::bench {

/// `url` (a libpq URI, postgres://… or postgresql://…, or a keyword string)
/// with its database replaced by `database`.
std::string urlWithDatabase(const std::string& url, const std::string& database);

class ScratchDatabase {
 public:
  /// Creates database `name` (CREATE DATABASE) on the server at `serverUrl`
  /// (any database of it), or, when that is empty, on a server started with
  /// `script start serverDir`.
  /// @throws std::runtime_error saying why there is none (no script, the
  ///         script failed, the server refused the connection or the CREATE)
  ScratchDatabase(const std::string& serverUrl, const std::filesystem::path& script,
                  const std::filesystem::path& serverDir, const std::string& name);
  /// Drops the database and stops the server if it started one.
  ~ScratchDatabase();
  ScratchDatabase(const ScratchDatabase&) = delete;
  ScratchDatabase& operator=(const ScratchDatabase&) = delete;

  /// The URL of the new database.
  const std::string& url() const { return url_; }
  /// Whether the server is the one started with the script.
  bool startedServer() const { return !serverDir_.empty(); }

  /// The server's current WAL insert position (pg_current_wal_insert_lsn),
  /// as text; empty when it cannot be read.
  std::string walPosition();
  /// WAL bytes written since `position` (by the whole server); −1 when it
  /// cannot be read.
  std::int64_t walBytesSince(const std::string& position);

 private:
  void dropDatabase();
  void stopServer();

  std::string serverUrl_, name_, url_;
  std::filesystem::path script_, serverDir_;
  /// A connection to the new database, for the WAL positions.
  pg_conn* probe_ = nullptr;
};

}  // namespace deform::bench

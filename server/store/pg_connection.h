#pragma once
/// libpq behind a small interface: a connection that reconnects on its next
/// use after a failure, a result that clears itself, and a fixed pool of
/// connections shared by threads. Every failure is a StorageError naming
/// PostgreSQL and the reason (errno ENOSPC for a full disk, SQLSTATE 53100;
/// ECONNREFUSED when the connection is lost or cannot be made; EIO for
/// anything else).

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

struct pg_conn;
struct pg_result;

namespace deform::server::pg {

/// How to reach the database.
struct ConnectOptions {
  /// A libpq connection URI (postgres://..., postgresql:///db?host=/dir) or
  /// keyword string (host=... dbname=...).
  std::string url;
  /// How long making a connection may take.
  std::chrono::seconds connectTimeout{3};
  /// How long one statement may run on the server; also bounds how long a
  /// silent peer keeps a request waiting (TCP keepalives and user timeout).
  std::chrono::seconds statementTimeout{10};
};

/// Statement parameters: text (format 0, its type inferred by the server) or
/// binary bytes (format 1, for bytea) and SQL NULL.
class Params {
 public:
  Params& text(std::string value);
  Params& number(std::int64_t value) { return text(std::to_string(value)); }
  Params& boolean(bool value) { return text(value ? "true" : "false"); }
  Params& bytes(std::string value);
  Params& null();

  int size() const { return static_cast<int>(values_.size()); }
  /// The parameter arrays for PQexecParams; valid while this object lives
  /// unchanged.
  const char* const* values() const;
  const int* lengths() const { return lengths_.data(); }
  const int* formats() const { return formats_.data(); }

 private:
  Params& add(std::string value, int format, bool isNull);
  std::vector<std::string> values_;
  std::vector<bool> nulls_;
  std::vector<int> lengths_, formats_;
  mutable std::vector<const char*> pointers_;
};

/// A statement's rows, in binary form (text and bytea as their bytes,
/// integers big-endian); cleared when it goes out of scope.
class Result {
 public:
  explicit Result(pg_result* result) : result_(result) {}
  Result(Result&& other) noexcept : result_(other.result_) { other.result_ = nullptr; }
  Result& operator=(Result&& other) noexcept;
  Result(const Result&) = delete;
  Result& operator=(const Result&) = delete;
  ~Result();

  int rows() const;
  bool isNull(int row, int column) const;
  /// A text or bytea column's bytes (empty for NULL); valid while this lives.
  std::string_view bytes(int row, int column) const;
  /// A smallint, integer or bigint column (0 for NULL).
  std::int64_t integer(int row, int column) const;
  bool boolean(int row, int column) const;

 private:
  pg_result* result_;
};

/// One connection, made on first use and again on the use after it broke,
/// so that the service recovers by itself when the database comes back.
/// Not thread-safe: one thread at a time (the Pool sees to that).
class Connection {
 public:
  explicit Connection(ConnectOptions options);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  /// Runs one statement with binary results.
  /// @throws StorageError on a failure (the connection is made again on the
  ///         next call when it was lost)
  Result exec(const char* sql, const Params& params = {});
  /// Runs statements without parameters (DDL, BEGIN, COMMIT).
  void run(const char* sql);
  /// The live libpq connection, made if needed.
  /// @throws StorageError when it cannot be made
  pg_conn* handle();
  /// Closes the connection; the next use makes a new one.
  void drop();
  /// Whether a transaction is open or failed (a ROLLBACK is due).
  bool inTransaction() const;

 private:
  /// Turns a failed result into a StorageError, dropping a lost connection.
  [[noreturn]] void fail(pg_result* result, const char* what);
  ConnectOptions options_;
  pg_conn* conn_ = nullptr;
};

/// libpq's (multi-line) message on one line, without its trailing newline.
std::string oneLine(const char* message);

/// Makes a connection, as Connection does.
/// @throws StorageError when it cannot be made
pg_conn* connect(const ConnectOptions& options);

/// A fixed number of connections shared by threads.
class Pool {
 public:
  Pool(const ConnectOptions& options, int size);

  /// A connection held until it goes out of scope; back in the pool then
  /// (rolled back first when a transaction was left open).
  class Lease {
   public:
    Lease(Pool& pool, std::unique_ptr<Connection> connection)
        : pool_(&pool), connection_(std::move(connection)) {}
    Lease(Lease&&) = default;
    ~Lease();
    Connection* operator->() const { return connection_.get(); }
    Connection& operator*() const { return *connection_; }

   private:
    Pool* pool_;
    std::unique_ptr<Connection> connection_;
  };
  /// Waits for a free connection.
  Lease acquire();

 private:
  void giveBack(std::unique_ptr<Connection> connection);
  std::mutex mutex_;
  std::condition_variable freed_;
  std::vector<std::unique_ptr<Connection>> free_;
};

/// BEGIN ... COMMIT on a connection; rolled back when it goes out of scope
/// uncommitted.
class Transaction {
 public:
  explicit Transaction(Connection& connection, const char* begin = "BEGIN");
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Connection& connection_;
  bool open_ = true;
};

}  // namespace deform::server::pg

#include "server/store/pg_connection.h"

#include <libpq-fe.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "server/session_file.h"

namespace deform::server::pg {
namespace {

/// The server's notices ("relation ... already exists, skipping") are not
/// for the service's log; errors come back as results.
void ignoreNotice(void*, const char*) {}

}  // namespace

std::string oneLine(const char* message) {
  std::string text;
  for (const char* c = message ? message : ""; *c; ++c) {
    const bool space = *c == '\n' || *c == '\t' || *c == ' ';
    if (!space)
      text += *c;
    else if (!text.empty() && text.back() != ' ')
      text += ' ';
  }
  if (!text.empty() && text.back() == ' ') text.pop_back();
  return text.empty() ? "unknown error" : text;
}

namespace {

/// The errno a failure maps to: ENOSPC for a full disk, ECONNREFUSED when
/// the database cannot be reached or went away, EIO otherwise.
int errnoOf(const char* sqlState, bool connectionLost) {
  if (sqlState && std::strcmp(sqlState, "53100") == 0) return ENOSPC;
  if (connectionLost) return ECONNREFUSED;
  // Class 08: connection exception; 57P01-57P03: the server shuts down or
  // cannot accept connections now.
  if (sqlState && (std::strncmp(sqlState, "08", 2) == 0 || std::strncmp(sqlState, "57P", 3) == 0))
    return ECONNREFUSED;
  return EIO;
}

/// The user's own `options` (from the URL), to keep beside the timeout.
std::string userOptions(const std::string& url) {
  char* error = nullptr;
  PQconninfoOption* parsed = PQconninfoParse(url.c_str(), &error);
  if (error) PQfreemem(error);
  std::string options;
  for (PQconninfoOption* option = parsed; option && option->keyword; ++option)
    if (std::strcmp(option->keyword, "options") == 0 && option->val) options = option->val;
  if (parsed) PQconninfoFree(parsed);
  return options;
}

}  // namespace

pg_conn* connect(const ConnectOptions& options) {
  const std::string connectTimeout =
      std::to_string(std::max<long>(1, options.connectTimeout.count()));
  const long statementSeconds = std::max<long>(1, options.statementTimeout.count());
  std::string serverOptions = userOptions(options.url);
  if (!serverOptions.empty()) serverOptions += ' ';
  serverOptions += "-c statement_timeout=" + std::to_string(statementSeconds * 1000);
  // A peer that stops answering (a dead host, a cut network) is noticed
  // within about the statement timeout: keepalives while idle, the TCP user
  // timeout while data is unacknowledged. Both are ignored on a Unix socket.
  const std::string keepalivesIdle = std::to_string(std::max<long>(1, statementSeconds / 2));
  const std::string userTimeout = std::to_string(statementSeconds * 1000);
  // The URL comes first so that what follows overrides it (expand_dbname).
  const char* keywords[] = {"dbname",           "connect_timeout",  "options",
                            "keepalives",       "keepalives_idle",  "keepalives_interval",
                            "keepalives_count", "tcp_user_timeout", nullptr};
  const char* values[] = {options.url.c_str(),
                          connectTimeout.c_str(),
                          serverOptions.c_str(),
                          "1",
                          keepalivesIdle.c_str(),
                          "1",
                          "3",
                          userTimeout.c_str(),
                          nullptr};
  PGconn* conn = PQconnectdbParams(keywords, values, 1);
  if (!conn) throw StorageError("PostgreSQL: cannot connect: out of memory", ENOMEM);
  if (PQstatus(conn) != CONNECTION_OK) {
    const std::string message = "PostgreSQL: cannot connect: " + oneLine(PQerrorMessage(conn));
    PQfinish(conn);
    throw StorageError(message, ECONNREFUSED);
  }
  PQsetNoticeProcessor(conn, ignoreNotice, nullptr);
  return conn;
}

// Params ---------------------------------------------------------------------

Params& Params::add(std::string value, int format, bool isNull) {
  lengths_.push_back(static_cast<int>(value.size()));
  values_.push_back(std::move(value));
  nulls_.push_back(isNull);
  formats_.push_back(format);
  return *this;
}

Params& Params::text(std::string value) { return add(std::move(value), 0, false); }
Params& Params::bytes(std::string value) { return add(std::move(value), 1, false); }
Params& Params::null() { return add({}, 0, true); }

const char* const* Params::values() const {
  pointers_.clear();
  for (std::size_t i = 0; i < values_.size(); ++i)
    pointers_.push_back(nulls_[i] ? nullptr : values_[i].data());
  return pointers_.data();
}

// Result ---------------------------------------------------------------------

Result& Result::operator=(Result&& other) noexcept {
  if (this != &other) {
    if (result_) PQclear(result_);
    result_ = other.result_;
    other.result_ = nullptr;
  }
  return *this;
}

Result::~Result() {
  if (result_) PQclear(result_);
}

int Result::rows() const { return result_ ? PQntuples(result_) : 0; }

bool Result::isNull(int row, int column) const { return PQgetisnull(result_, row, column) != 0; }

std::string_view Result::bytes(int row, int column) const {
  if (isNull(row, column)) return {};
  return {PQgetvalue(result_, row, column),
          static_cast<std::size_t>(PQgetlength(result_, row, column))};
}

std::int64_t Result::integer(int row, int column) const {
  const std::string_view raw = bytes(row, column);
  if (raw.size() != 2 && raw.size() != 4 && raw.size() != 8) return 0;
  // Big-endian two's complement, sign-extended from the first byte.
  std::int64_t value = static_cast<signed char>(raw[0]);
  for (std::size_t i = 1; i < raw.size(); ++i)
    value = (value << 8) | static_cast<unsigned char>(raw[i]);
  return value;
}

bool Result::boolean(int row, int column) const {
  const std::string_view raw = bytes(row, column);
  return !raw.empty() && raw[0] != 0;
}

// Connection -----------------------------------------------------------------

Connection::Connection(ConnectOptions options) : options_(std::move(options)) {}

Connection::~Connection() { drop(); }

void Connection::drop() {
  if (conn_) PQfinish(conn_);
  conn_ = nullptr;
}

pg_conn* Connection::handle() {
  // An idle connection has nothing to read unless the server closed it (a
  // restart, an administrator's termination): found without a round trip.
  if (conn_ && PQtransactionStatus(conn_) == PQTRANS_IDLE) {
    pollfd descriptor{PQsocket(conn_), POLLIN, 0};
    if (::poll(&descriptor, 1, 0) > 0 && !PQconsumeInput(conn_)) drop();
  }
  if (conn_ && PQstatus(conn_) != CONNECTION_OK) drop();
  if (!conn_) conn_ = connect(options_);
  return conn_;
}

bool Connection::inTransaction() const {
  if (!conn_) return false;
  const PGTransactionStatusType status = PQtransactionStatus(conn_);
  return status == PQTRANS_INTRANS || status == PQTRANS_INERROR || status == PQTRANS_ACTIVE;
}

void Connection::fail(PGresult* result, const char* what) {
  const char* state = result ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
  const std::string sqlState = state ? state : "";
  const std::string reason = oneLine(result ? PQresultErrorMessage(result) : PQerrorMessage(conn_));
  if (result) PQclear(result);
  const bool lost = PQstatus(conn_) != CONNECTION_OK;
  if (lost) drop();
  throw StorageError(std::string("PostgreSQL: ") + what + " failed: " + reason,
                     errnoOf(sqlState.empty() ? nullptr : sqlState.c_str(), lost));
}

Result Connection::exec(const char* sql, const Params& params) {
  PGconn* conn = handle();
  PGresult* result = PQexecParams(conn, sql, params.size(), nullptr, params.values(),
                                  params.lengths(), params.formats(), 1);
  const ExecStatusType status = result ? PQresultStatus(result) : PGRES_FATAL_ERROR;
  if (status != PGRES_TUPLES_OK && status != PGRES_COMMAND_OK) fail(result, "a query");
  return Result(result);
}

void Connection::run(const char* sql) {
  PGconn* conn = handle();
  PGresult* result = PQexec(conn, sql);
  const ExecStatusType status = result ? PQresultStatus(result) : PGRES_FATAL_ERROR;
  if (status != PGRES_TUPLES_OK && status != PGRES_COMMAND_OK) fail(result, "a statement");
  PQclear(result);
}

// Pool -----------------------------------------------------------------------

Pool::Pool(const ConnectOptions& options, int size) {
  for (int i = 0; i < std::max(1, size); ++i)
    free_.push_back(std::make_unique<Connection>(options));
}

Pool::Lease Pool::acquire() {
  std::unique_lock<std::mutex> lock(mutex_);
  freed_.wait(lock, [&] { return !free_.empty(); });
  std::unique_ptr<Connection> connection = std::move(free_.back());
  free_.pop_back();
  return Lease(*this, std::move(connection));
}

void Pool::giveBack(std::unique_ptr<Connection> connection) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(connection));
  }
  freed_.notify_one();
}

Pool::Lease::~Lease() {
  if (!connection_) return;
  if (connection_->inTransaction()) {
    try {
      connection_->run("ROLLBACK");
    } catch (const StorageError&) {
      connection_->drop();
    }
  }
  pool_->giveBack(std::move(connection_));
}

// Transaction ----------------------------------------------------------------

Transaction::Transaction(Connection& connection, const char* begin) : connection_(connection) {
  connection_.run(begin);
}

Transaction::~Transaction() {
  if (!open_ || !connection_.inTransaction()) return;
  try {
    connection_.run("ROLLBACK");
  } catch (const StorageError&) {
    connection_.drop();
  }
}

void Transaction::commit() {
  open_ = false;
  connection_.run("COMMIT");
}

}  // namespace deform::server::pg

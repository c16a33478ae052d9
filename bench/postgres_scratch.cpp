#include "bench/postgres_scratch.h"

#include <libpq-fe.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <stdexcept>

namespace deform::bench {
namespace {

bool isUri(const std::string& url) {
  return url.rfind("postgres://", 0) == 0 || url.rfind("postgresql://", 0) == 0;
}

std::string shellQuoted(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

/// Runs `command` through the shell; its standard output.
/// @throws std::runtime_error when it exits with another status than 0
std::string runCommand(const std::string& command, const std::string& what) {
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error(what + " could not be run");
  std::string output;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) output.append(buffer, n);
  const int status = ::pclose(pipe);
  if (status != 0)
    throw std::runtime_error(what + " failed (exit status " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : status) +
                             "; its messages are above)");
  return output;
}

/// libpq's message on one line: its lines joined, the last newline dropped.
std::string oneLine(std::string message) {
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  std::string line;
  for (char c : message)
    if (c == '\n' || c == '\t') {
      if (!line.empty() && line.back() != ' ') line += ' ';
    } else {
      line += c;
    }
  return line;
}

/// Connects to `url`.
/// @throws std::runtime_error with libpq's message
PGconn* connect(const std::string& url) {
  PGconn* connection = PQconnectdb(url.c_str());
  if (PQstatus(connection) != CONNECTION_OK) {
    const std::string message = oneLine(PQerrorMessage(connection));
    PQfinish(connection);
    throw std::runtime_error("cannot connect to " + url + ": " + message);
  }
  return connection;
}

/// Runs one statement; its first value ("" when none).
/// @throws std::runtime_error with the server's message
std::string query(PGconn* connection, const std::string& statement) {
  PGresult* result = PQexec(connection, statement.c_str());
  const ExecStatusType status = PQresultStatus(result);
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    const std::string message = oneLine(PQresultErrorMessage(result));
    PQclear(result);
    throw std::runtime_error(statement + ": " + message);
  }
  std::string value;
  if (status == PGRES_TUPLES_OK && PQntuples(result) > 0 && PQnfields(result) > 0)
    value = PQgetvalue(result, 0, 0);
  PQclear(result);
  return value;
}

}  // namespace

std::string urlWithDatabase(const std::string& url, const std::string& database) {
  if (!isUri(url)) return url + " dbname=" + database;
  const std::size_t authority = url.find("://") + 3;
  const std::size_t queryStart = std::min(url.find('?', authority), url.size());
  const std::size_t path = url.find('/', authority);
  if (path == std::string::npos || path > queryStart)
    return url.substr(0, queryStart) + "/" + database + url.substr(queryStart);
  return url.substr(0, path) + "/" + database + url.substr(queryStart);
}

ScratchDatabase::ScratchDatabase(const std::string& serverUrl,
                                 const std::filesystem::path& script,
                                 const std::filesystem::path& serverDir, const std::string& name)
    : serverUrl_(serverUrl), name_(name), script_(script) {
  if (serverUrl_.empty()) {
    if (!std::filesystem::exists(script_))
      throw std::runtime_error(script_.string() + " is not there, and neither --postgres nor "
                               "DEFORM_TEST_POSTGRES names a server");
    std::cerr << "starting a PostgreSQL server with " << script_.string() << "...\n";
    runCommand(shellQuoted(script_.string()) + " start " + shellQuoted(serverDir.string()),
               script_.filename().string() + " start");
    serverDir_ = serverDir;
    std::ifstream in(serverDir / "url");
    std::getline(in, serverUrl_);
    if (serverUrl_.empty()) {
      stopServer();
      throw std::runtime_error(script_.filename().string() + " start wrote no URL to " +
                               (serverDir / "url").string());
    }
  }
  try {
    PGconn* admin = connect(serverUrl_);
    try {
      query(admin, "CREATE DATABASE " + name_);
    } catch (...) {
      PQfinish(admin);
      throw;
    }
    PQfinish(admin);
    url_ = urlWithDatabase(serverUrl_, name_);
    probe_ = connect(url_);
  } catch (...) {
    if (!url_.empty()) dropDatabase();
    stopServer();
    throw;
  }
}

ScratchDatabase::~ScratchDatabase() {
  if (probe_) PQfinish(probe_);
  dropDatabase();
  stopServer();
}

void ScratchDatabase::dropDatabase() {
  PGconn* admin = nullptr;
  try {
    admin = connect(serverUrl_);
    try {
      // FORCE (PostgreSQL 13 and later) ends connections left open.
      query(admin, "DROP DATABASE IF EXISTS " + name_ + " WITH (FORCE)");
    } catch (const std::exception&) {
      query(admin, "DROP DATABASE IF EXISTS " + name_);
    }
  } catch (const std::exception& e) {
    std::cerr << "could not drop database " << name_ << ": " << e.what() << "\n";
  }
  if (admin) PQfinish(admin);
}

void ScratchDatabase::stopServer() {
  if (serverDir_.empty()) return;
  try {
    runCommand(shellQuoted(script_.string()) + " stop " + shellQuoted(serverDir_.string()),
               script_.filename().string() + " stop");
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
  }
  serverDir_.clear();
}

std::string ScratchDatabase::walPosition() {
  try {
    return query(probe_, "SELECT pg_current_wal_insert_lsn()::text");
  } catch (const std::exception&) {
    return "";
  }
}

std::int64_t ScratchDatabase::walBytesSince(const std::string& position) {
  if (position.empty()) return -1;
  try {
    return std::stoll(
        query(probe_, "SELECT pg_wal_lsn_diff(pg_current_wal_insert_lsn(), '" + position +
                          "')::bigint"));
  } catch (const std::exception&) {
    return -1;
  }
}

}  // namespace deform::bench

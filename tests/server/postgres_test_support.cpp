// The test databases: created through libpq on the fixture's server, and
// dropped by a Catch listener when the test case that made them ends.
#define CATCH_CONFIG_EXTERNAL_INTERFACES
#include "postgres_test_support.h"

#include <libpq-fe.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <random>
#include <vector>

namespace deform::test {
namespace {

/// The URL of the fixture's server.
std::string serverUrl() {
  const char* url = std::getenv("DEFORM_TEST_POSTGRES");
  if (!url || !*url) {
    FAIL(
        "this test needs the PostgreSQL server of ctest's \"postgres\" fixture, whose URL is "
        "in DEFORM_TEST_POSTGRES: run it through ctest (ctest -R NAME starts the server too)");
  }
  return url;
}

using Connection = std::unique_ptr<PGconn, decltype(&PQfinish)>;

Connection connect(const std::string& url) {
  Connection connection(PQconnectdb(url.c_str()), &PQfinish);
  if (!connection || PQstatus(connection.get()) != CONNECTION_OK) {
    FAIL("cannot connect to the test server "
         << url << ": " << (connection ? PQerrorMessage(connection.get()) : "out of memory"));
  }
  return connection;
}

/// Runs one command; an empty string when it succeeded, else libpq's message.
std::string execute(PGconn* connection, const std::string& sql) {
  std::unique_ptr<PGresult, decltype(&PQclear)> result(PQexec(connection, sql.c_str()), &PQclear);
  if (result && PQresultStatus(result.get()) == PGRES_COMMAND_OK) return {};
  return PQerrorMessage(connection);
}

/// `url` with its database (the URI's path) replaced by `database`.
std::string withDatabase(const std::string& url, const std::string& database) {
  const std::size_t scheme = url.find("://");
  if (scheme == std::string::npos) FAIL("DEFORM_TEST_POSTGRES is not a postgresql:// URL: " << url);
  const std::size_t authority = scheme + 3;
  const std::size_t query = url.find('?', authority);
  std::size_t path = url.find('/', authority);
  if (path > query) path = query;
  const std::string rest = query == std::string::npos ? "" : url.substr(query);
  return url.substr(0, path) + "/" + database + rest;
}

/// The databases made during the current test case, dropped when it ends.
class DatabaseRegistry {
 public:
  void add(std::string name) {
    std::lock_guard lock(mutex_);
    names_.push_back(std::move(name));
  }

  /// Drops them all, disconnecting whatever is still connected. A database
  /// that cannot be dropped is reported and left to the server's removal by
  /// the fixture's cleanup.
  void dropAll() {
    std::vector<std::string> names;
    {
      std::lock_guard lock(mutex_);
      names.swap(names_);
    }
    if (names.empty()) return;
    const char* url = std::getenv("DEFORM_TEST_POSTGRES");
    Connection connection(url ? PQconnectdb(url) : nullptr, &PQfinish);
    for (const std::string& name : names) {
      const std::string error =
          connection && PQstatus(connection.get()) == CONNECTION_OK
              ? execute(connection.get(), "DROP DATABASE IF EXISTS " + name + " WITH (FORCE)")
              : "no connection to the test server";
      if (!error.empty())
        std::fprintf(stderr, "could not drop test database %s: %s\n", name.c_str(), error.c_str());
    }
  }

 private:
  std::mutex mutex_;
  std::vector<std::string> names_;
};

DatabaseRegistry& registry() {
  static DatabaseRegistry databases;
  return databases;
}

struct DropDatabasesAtEnd : Catch::TestEventListenerBase {
  using TestEventListenerBase::TestEventListenerBase;
  void testCaseEnded(const Catch::TestCaseStats& stats) override {
    registry().dropAll();
    TestEventListenerBase::testCaseEnded(stats);
  }
};
CATCH_REGISTER_LISTENER(DropDatabasesAtEnd)

}  // namespace

std::string freshPostgresDatabase() {
  const std::string url = serverUrl();
  const Connection connection = connect(url);
  std::random_device random;
  char name[32];
  std::snprintf(name, sizeof name, "deform_t_%08x%08x", random(), random());
  const std::string error = execute(connection.get(), std::string("CREATE DATABASE ") + name);
  if (!error.empty()) FAIL("cannot create the test database " << name << ": " << error);
  registry().add(name);
  return withDatabase(url, name);
}

}  // namespace deform::test

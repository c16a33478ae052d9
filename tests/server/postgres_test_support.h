#pragma once
/// A database of its own for each test case that needs PostgreSQL, on the
/// server that ctest's "postgres" fixture starts (tests/postgres): its URL
/// is in DEFORM_TEST_POSTGRES.

#include <string>

namespace deform::test {

/// Creates an empty database `deform_t_<random>` on the test server; it is
/// dropped when the current test case ends (with every connection to it).
/// @return its URL, for PgOptions::url or PQconnectdb
/// Fails the test case when DEFORM_TEST_POSTGRES is not set (the test was
/// run without ctest's fixture) or the server cannot be reached.
std::string freshPostgresDatabase();

}  // namespace deform::test

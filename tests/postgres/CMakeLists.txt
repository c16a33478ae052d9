# A PostgreSQL server of the build tree's own for the tests that need one
# (fixture "postgres"): pg-server.sh starts Debian's PostgreSQL on a Unix
# socket before them and removes it after them. A test that needs it calls
# deform_needs_postgres(name...), which gives it
#   DEFORM_TEST_POSTGRES        the server's URL (database "postgres", superuser "postgres")
#   DEFORM_TEST_POSTGRES_DATA   its data directory
#   DEFORM_TEST_POSTGRES_CTL    "pg-server.sh DIR": run the script with restart, pause or
#                               resume before DIR (stop would remove the data)
set(DEFORM_PG_SCRIPT "${CMAKE_CURRENT_SOURCE_DIR}/pg-server.sh")
set(DEFORM_PG_DIR "${CMAKE_CURRENT_BINARY_DIR}/server")
# A Unix socket's path is limited to 107 bytes, so the socket sits in a
# short directory of this build tree's own (one per build tree, so that two
# trees can test at once).
string(SHA1 _pg_build_hash "${CMAKE_BINARY_DIR}")
string(SUBSTRING "${_pg_build_hash}" 0 12 _pg_build_hash)
set(DEFORM_PG_SOCKET_DIR "/tmp/deform-pg-${_pg_build_hash}")

add_test(NAME postgres_start COMMAND "${DEFORM_PG_SCRIPT}" start "${DEFORM_PG_DIR}" "${DEFORM_PG_SOCKET_DIR}")
set_tests_properties(postgres_start PROPERTIES FIXTURES_SETUP postgres LABELS postgres TIMEOUT 120)
add_test(NAME postgres_stop COMMAND "${DEFORM_PG_SCRIPT}" stop "${DEFORM_PG_DIR}")
set_tests_properties(postgres_stop PROPERTIES FIXTURES_CLEANUP postgres LABELS postgres TIMEOUT 120)

set_property(GLOBAL PROPERTY DEFORM_PG_ENVIRONMENT
  "DEFORM_TEST_POSTGRES=postgresql:///postgres?host=${DEFORM_PG_SOCKET_DIR}&user=postgres"
  "DEFORM_TEST_POSTGRES_DATA=${DEFORM_PG_DIR}/data"
  "DEFORM_TEST_POSTGRES_CTL=${DEFORM_PG_SCRIPT} ${DEFORM_PG_DIR}")

# Gives the tests the server: they run after postgres_start (which ctest
# adds to any selection of them) and get its URL in their environment, added
# to the ENVIRONMENT they already have. They run one at a time, since some
# stop and restart the server under the others' feet.
function(deform_needs_postgres)
  get_property(_pg_environment GLOBAL PROPERTY DEFORM_PG_ENVIRONMENT)
  foreach(_test IN LISTS ARGN)
    set_property(TEST "${_test}" APPEND PROPERTY FIXTURES_REQUIRED postgres)
    set_property(TEST "${_test}" APPEND PROPERTY ENVIRONMENT ${_pg_environment})
    set_property(TEST "${_test}" APPEND PROPERTY LABELS postgres)
    set_property(TEST "${_test}" APPEND PROPERTY RESOURCE_LOCK postgres_server)
  endforeach()
endfunction()

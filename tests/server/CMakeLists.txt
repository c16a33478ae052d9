# Server tests: handler and wire-format tests without sockets, and real HTTP
# tests on an ephemeral loopback port.

add_executable(server_unit_tests
  app_test.cpp
  codec_test.cpp
  config_test.cpp
  router_test.cpp
  session_store_test.cpp
)
target_link_libraries(server_unit_tests PRIVATE
  deform_server_lib Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(server_unit_tests TEST_PREFIX "server: ")

add_executable(server_http_tests
  http_concurrency_test.cpp
  http_deform_test.cpp
  http_errors_test.cpp
  http_persistence_test.cpp
  http_shapes_test.cpp
  http_test_support.cpp
)
target_link_libraries(server_http_tests PRIVATE
  deform_server_lib PkgConfig::HTTPLIB Threads::Threads Catch2::Catch2WithMain deform_warnings)

# The HTTP tests record what they send and receive for the schema validator
# (tests/schema, fixture "responses"); the folder is emptied first.
set(DEFORM_RESPONSE_DUMP_DIR "${CMAKE_BINARY_DIR}/responses")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/clean_response_dump.cmake"
     "file(REMOVE_RECURSE \"${DEFORM_RESPONSE_DUMP_DIR}\")\n"
     "file(MAKE_DIRECTORY \"${DEFORM_RESPONSE_DUMP_DIR}\")\n")
add_test(NAME server_http_dump_clean
         COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/clean_response_dump.cmake")
set_tests_properties(server_http_dump_clean PROPERTIES FIXTURES_SETUP dump_clean)

catch_discover_tests(server_http_tests
  TEST_PREFIX "server http: "
  PROPERTIES
    ENVIRONMENT "DEFORM_RESPONSE_DUMP_DIR=${DEFORM_RESPONSE_DUMP_DIR}"
    FIXTURES_SETUP responses
    FIXTURES_REQUIRED dump_clean
    TIMEOUT 120)

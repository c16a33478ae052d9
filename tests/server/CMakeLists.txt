# Server tests: handler and wire-format tests without sockets, and real HTTP
# tests on an ephemeral loopback port.
#
# deform_server_lib links OpenImageIO (heat maps), which costs about 0.4 s per
# process start, so the test cases are not registered one per process
# (catch_discover_tests) but one ctest test per source file, running that
# file's cases in one process (Catch's file-name tags, "-#"). An empty group
# fails ("-w NoTests"), so a renamed file cannot drop its tests silently.
function(deform_add_test_groups target prefix)
  cmake_parse_arguments(ARG "" "" "FILES;PROPERTIES" ${ARGN})
  foreach(file IN LISTS ARG_FILES)
    get_filename_component(stem "${file}" NAME_WE)
    add_test(NAME "${prefix}${stem}" COMMAND ${target} "-#" "[#${stem}]" -w NoTests)
    if(ARG_PROPERTIES)
      set_tests_properties("${prefix}${stem}" PROPERTIES ${ARG_PROPERTIES})
    endif()
  endforeach()
endfunction()

set(SERVER_UNIT_TEST_FILES
  app_security_test.cpp
  app_test.cpp
  binary_reply_test.cpp
  codec_test.cpp
  config_test.cpp
  file_medium_test.cpp
  heap_trimmer_test.cpp
  hostile_input_test.cpp
  http_parser_test.cpp
  jobs_test.cpp
  logging_test.cpp
  methods_test.cpp
  multipart_test.cpp
  pg_medium_test.cpp
  replica_weights_test.cpp
  router_test.cpp
  session_store_test.cpp
  skinning_codec_test.cpp
  store_faults_test.cpp
  store_parts_test.cpp
)
add_executable(server_unit_tests ${SERVER_UNIT_TEST_FILES})
target_link_libraries(server_unit_tests PRIVATE
  deform_server_lib Catch2::Catch2WithMain deform_warnings)
# methods_test reads the schemas and the page's method list from the source tree.
target_compile_definitions(server_unit_tests PRIVATE DEFORM_REPO_ROOT="${PROJECT_SOURCE_DIR}")
deform_add_test_groups(server_unit_tests "server: " FILES ${SERVER_UNIT_TEST_FILES}
  PROPERTIES TIMEOUT 300)

set(SERVER_HTTP_TEST_FILES
  http_concurrency_test.cpp
  http_crash_test.cpp
  http_cutout_test.cpp
  http_deform_test.cpp
  http_pins_test.cpp
  http_remesh_test.cpp
  http_delete_race_test.cpp
  http_errors_test.cpp
  http_hostile_test.cpp
  http_jobs_test.cpp
  http_methods_test.cpp
  http_metrics_test.cpp
  http_persistence_test.cpp
  http_poses_test.cpp
  http_security_test.cpp
  http_shapes_test.cpp
  http_shutdown_test.cpp
  http_skinning_errors_test.cpp
  http_skinning_test.cpp
  http_strict_fields_test.cpp
  http_warp_test.cpp
)
add_executable(server_http_tests ${SERVER_HTTP_TEST_FILES} http_test_support.cpp)
target_link_libraries(server_http_tests PRIVATE
  deform_server_lib deform_image PkgConfig::HTTPLIB Threads::Threads Catch2::Catch2WithMain
  deform_warnings)
target_compile_definitions(server_http_tests PRIVATE
  DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data"
  DEFORM_SERVER_BINARY="$<TARGET_FILE:deform-server>")
add_dependencies(server_http_tests deform-server)

# The HTTP tests record what they send and receive for the schema validator
# (tests/schema, fixture "responses"); the folder is emptied first.
set(DEFORM_RESPONSE_DUMP_DIR "${CMAKE_BINARY_DIR}/responses")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/clean_response_dump.cmake"
     "file(REMOVE_RECURSE \"${DEFORM_RESPONSE_DUMP_DIR}\")\n"
     "file(MAKE_DIRECTORY \"${DEFORM_RESPONSE_DUMP_DIR}\")\n")
add_test(NAME server_http_dump_clean
         COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/clean_response_dump.cmake")
set_tests_properties(server_http_dump_clean PROPERTIES FIXTURES_SETUP dump_clean)

deform_add_test_groups(server_http_tests "server http: " FILES ${SERVER_HTTP_TEST_FILES}
  PROPERTIES
    ENVIRONMENT "DEFORM_RESPONSE_DUMP_DIR=${DEFORM_RESPONSE_DUMP_DIR}"
    FIXTURES_SETUP responses
    FIXTURES_REQUIRED dump_clean
    TIMEOUT 300)
# The longest of these (about their seconds under the sanitizers) start
# first: ctest runs tests in descending COST until it has timings of its
# own, so on a fresh clone the -j2 run otherwise ended with the shutdown
# test, started last, running alone for a minute.
set_tests_properties("server http: http_shutdown_test" PROPERTIES COST 60)
set_tests_properties("server: hostile_input_test" PROPERTIES COST 35)
set_tests_properties("server http: http_delete_race_test" PROPERTIES COST 17)

# The Medium contract on both mediums (medium_suite_test.cpp), as two tests:
# the files part needs nothing, the PostgreSQL part the server of the
# "postgres" fixture (tests/postgres).
if(NOT TARGET PkgConfig::LIBPQ)
  pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
endif()
add_executable(server_medium_tests medium_suite_test.cpp postgres_test_support.cpp)
target_link_libraries(server_medium_tests PRIVATE
  deform_server_lib PkgConfig::LIBPQ Threads::Threads Catch2::Catch2WithMain deform_warnings)
add_test(NAME "server: medium_suite_test files"
         COMMAND server_medium_tests "[medium][files]" -w NoTests)
add_test(NAME "server: medium_suite_test postgres"
         COMMAND server_medium_tests "[medium][postgres]" -w NoTests)
set_tests_properties("server: medium_suite_test files" "server: medium_suite_test postgres"
  PROPERTIES TIMEOUT 300)
set_tests_properties("server: medium_suite_test files" PROPERTIES COST 12)
deform_needs_postgres("server: medium_suite_test postgres" "server: pg_medium_test")
deform_precompile_headers(server_unit_tests ${DEFORM_PCH_EIGEN} <catch2/catch.hpp> <nlohmann/json.hpp>)
deform_precompile_headers(server_http_tests ${DEFORM_PCH_EIGEN} <catch2/catch.hpp> <nlohmann/json.hpp>)

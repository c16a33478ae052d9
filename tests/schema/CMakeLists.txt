# Wire-format checks run by node: the OpenAPI document and JSON Schemas in proto/
# are validated, and the messages that the server tests record under
# ${CMAKE_BINARY_DIR}/responses are checked against them.

file(RELATIVE_PATH _schema_tests_rel "${PROJECT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
set(_schema_tests_install_hint
    "Install Node.js 18 or newer with npm (Debian: apt-get install nodejs npm), then run\n"
    "  npm ci --prefix ${_schema_tests_rel}\n"
    "from ${PROJECT_SOURCE_DIR}, or configure with -DDEFORM_BUILD_TESTS=OFF.")

find_program(NODE_EXECUTABLE NAMES node nodejs DOC "Node.js, for the wire-format tests")

# What is missing, if anything. A build without the tools still configures
# (so the server builds on a machine without Node.js), but the suite then
# holds one failing test that says what to install: it never passes silently.
set(_schema_tests_missing "")
if(NOT NODE_EXECUTABLE)
  set(_schema_tests_missing "node was not found")
else()
  execute_process(COMMAND "${NODE_EXECUTABLE}" --version
                  OUTPUT_VARIABLE _node_version OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE _node_result)
  string(REGEX MATCH "^[^\n]*" _node_version "${_node_version}")
  string(REGEX REPLACE "^v" "" _node_version "${_node_version}")
  if(NOT _node_result EQUAL 0 OR _node_version VERSION_LESS 18)
    set(_schema_tests_missing "Node.js 18 or newer is needed; ${NODE_EXECUTABLE} is '${_node_version}'")
  endif()
endif()
if(NOT _schema_tests_missing)
  # The packages installed from package-lock.json by `npm ci`.
  foreach(_pkg IN ITEMS @apidevtools/swagger-parser ajv ajv-formats)
    if(NOT EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/node_modules/${_pkg}/package.json")
      set(_schema_tests_missing "the npm package ${_pkg} is not installed in ${CMAKE_CURRENT_SOURCE_DIR}/node_modules")
      break()
    endif()
  endforeach()
endif()
if(_schema_tests_missing)
  string(CONCAT _schema_tests_message "The wire-format tests cannot run: " "${_schema_tests_missing}. "
         ${_schema_tests_install_hint})
  message(WARNING "${_schema_tests_message}")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[${_schema_tests_message}]==])\n")
  add_test(NAME wire_format_tools_missing
           COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  set_tests_properties(wire_format_tools_missing PROPERTIES LABELS "schema")
  return()
endif()
message(STATUS "Wire-format tests: node ${_node_version} (${NODE_EXECUTABLE})")

add_test(NAME openapi_valid
         COMMAND "${NODE_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/validate_openapi.mjs"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

add_test(NAME schema_validator_selftest
         COMMAND "${NODE_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/selftest.mjs"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

# The server tests are the setup of the "responses" fixture: they fill this folder.
add_test(NAME responses_match_schemas
         COMMAND "${NODE_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/validate_responses.mjs"
                 "${CMAKE_BINARY_DIR}/responses"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

set_tests_properties(openapi_valid schema_validator_selftest responses_match_schemas
                     PROPERTIES LABELS "schema" TIMEOUT 120)
set_tests_properties(responses_match_schemas PROPERTIES FIXTURES_REQUIRED responses)

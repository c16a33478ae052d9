# The Dockerfile, checked without a Docker engine (there is none on the CI
# machines): dockerfilelint and the image's build and run conventions. Missing
# tools leave one failing test that says what to install.
find_program(NODE_EXECUTABLE NAMES node nodejs)
if(NOT NODE_EXECUTABLE OR NOT EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/node_modules/dockerfilelint/package.json")
  set(_docker_missing "node and npm's dockerfilelint are needed (npm ci --prefix tests/docker)")
  message(WARNING "The Dockerfile checks cannot run: ${_docker_missing}.")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[The Dockerfile checks cannot run: ${_docker_missing}.]==])\n")
  add_test(NAME dockerfile_tools_missing
           COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  return()
endif()
add_test(NAME dockerfile_checks
         COMMAND "${NODE_EXECUTABLE}" --test "${CMAKE_CURRENT_SOURCE_DIR}/dockerfile.test.mjs"
         WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
set_tests_properties(dockerfile_checks PROPERTIES TIMEOUT 60)

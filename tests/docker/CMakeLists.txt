# The container image. `container_image` builds it from the Dockerfile with
# Podman and runs it for real (scripts/container-test.sh: the API, the user,
# the stop on SIGTERM, the data volume across a restart). It needs root; where
# Podman cannot be installed or run, it says why and is reported as skipped.
# A cold build (the base image, the packages, the compile) takes several
# minutes on two cores, so it runs alone; `ctest -LE container` leaves it out.
find_program(BASH_EXECUTABLE bash REQUIRED)
add_test(NAME container_image
         COMMAND "${BASH_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/scripts/container-test.sh")
set_tests_properties(container_image PROPERTIES
  LABELS "container" TIMEOUT 3600 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)

# The Dockerfile's conventions, checked in a second without building it:
# dockerfilelint and the rules in dockerfile.test.mjs (what the build stage
# runs, what the run stage holds). Missing tools leave one failing test that
# says what to install.
find_program(NODE_EXECUTABLE NAMES node nodejs)
if(NOT NODE_EXECUTABLE OR NOT EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/node_modules/dockerfilelint/package.json")
  set(_docker_missing "node and npm's dockerfilelint are needed (npm ci --prefix tests/docker)")
  message(WARNING "The Dockerfile checks cannot run: ${_docker_missing}.")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[The Dockerfile checks cannot run: ${_docker_missing}.]==])\n")
  add_test(NAME dockerfile_tools_missing
           COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  set_tests_properties(dockerfile_tools_missing PROPERTIES LABELS "container")
  return()
endif()
add_test(NAME dockerfile_checks
         COMMAND "${NODE_EXECUTABLE}" --test "${CMAKE_CURRENT_SOURCE_DIR}/dockerfile.test.mjs"
         WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
set_tests_properties(dockerfile_checks PROPERTIES LABELS "container" TIMEOUT 60)

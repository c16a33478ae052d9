# Three deform-server replicas sharing one store behind Debian's nginx,
# configured by deploy/nginx.conf; one is killed with SIGKILL under load.
# deploy_replicas shares a data directory; deploy_replicas_postgres a
# PostgreSQL database of the test fixture (tests/postgres), which it also
# stops and starts under load.
# Missing tools leave one failing test that says what to install.
find_program(NODE_EXECUTABLE NAMES node nodejs)
find_program(NGINX_EXECUTABLE NAMES nginx PATHS /usr/sbin NO_DEFAULT_PATH)
find_program(NGINX_EXECUTABLE NAMES nginx)
set(_deploy_missing "")
if(NOT NODE_EXECUTABLE)
  set(_deploy_missing "node was not found")
elseif(NOT NGINX_EXECUTABLE)
  set(_deploy_missing "nginx was not found (apt-get install nginx)")
endif()

if(_deploy_missing)
  message(WARNING "The replica tests cannot run: ${_deploy_missing}.")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[The replica tests cannot run: ${_deploy_missing}.]==])\n")
  add_test(NAME deploy_tools_missing COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  set_tests_properties(deploy_tools_missing PROPERTIES LABELS "deploy")
  return()
endif()

add_test(NAME deploy_replicas
         COMMAND "${NODE_EXECUTABLE}" --test "${CMAKE_CURRENT_SOURCE_DIR}/replicas.test.mjs"
         WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
set_tests_properties(deploy_replicas PROPERTIES
  LABELS "deploy" TIMEOUT 120
  ENVIRONMENT "DEFORM_SERVER=$<TARGET_FILE:deform-server>;NGINX=${NGINX_EXECUTABLE};DEFORM_NGINX_CONF=${PROJECT_SOURCE_DIR}/deploy/nginx.conf")

# The same on PostgreSQL, in a database of its own that the test creates
# through the fixture's maintenance URL. deform_needs_postgres adds the
# fixture and its environment (DEFORM_TEST_POSTGRES, _DATA, _CTL); this
# file's settings are appended after it.
if(COMMAND deform_needs_postgres)
  find_program(PSQL_EXECUTABLE NAMES psql PATHS /usr/lib/postgresql/15/bin)
  if(NOT PSQL_EXECUTABLE)
    set(PSQL_EXECUTABLE psql)
  endif()
  add_test(NAME deploy_replicas_postgres
           COMMAND "${NODE_EXECUTABLE}" --test "${CMAKE_CURRENT_SOURCE_DIR}/replicas.test.mjs"
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
  deform_needs_postgres(deploy_replicas_postgres)
  # It stops the fixture's PostgreSQL for a while: nothing else may use it then.
  set_tests_properties(deploy_replicas_postgres PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)
  set_property(TEST deploy_replicas_postgres APPEND PROPERTY LABELS deploy)
  set_property(TEST deploy_replicas_postgres APPEND PROPERTY ENVIRONMENT
    "DEFORM_SERVER=$<TARGET_FILE:deform-server>" "NGINX=${NGINX_EXECUTABLE}"
    "DEFORM_NGINX_CONF=${PROJECT_SOURCE_DIR}/deploy/nginx.conf"
    "DEFORM_REPLICA_STORE=postgresql" "PSQL=${PSQL_EXECUTABLE}")
else()
  message(STATUS "deploy_replicas_postgres is left out: no deform_needs_postgres (tests/postgres)")
endif()

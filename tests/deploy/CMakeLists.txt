# Three deform-server replicas on one data directory behind Debian's nginx,
# configured by deploy/nginx.conf; one is killed with SIGKILL under load.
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

# The black-box audit of deform-server (scripts/audit.mjs) in its short run:
# deleted sessions that must stay deleted, 1e308 drags that must not destroy
# a session, slow clients beside /healthz and drags, the memory of hostile
# requests and after deletes, and seeded mutations of every route. It measures
# memory and latency, so it runs alone. Missing node leaves one failing test
# that says so, so the suite never passes without it.
find_program(NODE_EXECUTABLE NAMES node nodejs)

if(NOT NODE_EXECUTABLE)
  message(WARNING "The audit cannot run: node was not found.")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[The audit cannot run: node was not found.]==])\n")
  add_test(NAME audit_tools_missing COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  set_tests_properties(audit_tools_missing PROPERTIES LABELS "server;http")
  return()
endif()

add_test(NAME audit_quick
         COMMAND "${NODE_EXECUTABLE}" "${CMAKE_SOURCE_DIR}/scripts/audit.mjs" --quick
                 --server $<TARGET_FILE:deform-server>
         WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
set_tests_properties(audit_quick PROPERTIES
  LABELS "server;http" TIMEOUT 180 RUN_SERIAL TRUE)

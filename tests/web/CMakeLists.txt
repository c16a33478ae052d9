# The drag page in a real browser: Debian's Chromium driven by playwright-core,
# against a deform-server started by the test. Missing tools leave one failing
# test that says what to install, so the suite never passes without it.
find_program(NODE_EXECUTABLE NAMES node nodejs)
find_program(CHROMIUM_EXECUTABLE NAMES chromium PATHS /usr/bin)

# The page's pure modules (handles, hit tests, history, the request queue, ...)
# under node's own test runner: no browser, no server. Run from unit/, where
# `node --test` finds every *.test.mjs itself (a folder argument is read as a
# glob pattern by newer node).
if(NODE_EXECUTABLE)
  add_test(NAME web_units COMMAND "${NODE_EXECUTABLE}" --test
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/unit")
  set_tests_properties(web_units PROPERTIES LABELS "web" TIMEOUT 60)
endif()

set(_web_missing "")
if(NOT NODE_EXECUTABLE)
  set(_web_missing "node was not found")
elseif(NOT CHROMIUM_EXECUTABLE)
  set(_web_missing "chromium was not found (apt-get install chromium)")
elseif(NOT EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/node_modules/playwright-core/package.json")
  set(_web_missing "playwright-core is not installed (npm ci --prefix tests/web)")
endif()

if(_web_missing)
  message(WARNING "The browser tests cannot run: ${_web_missing}.")
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake"
       "message(FATAL_ERROR [==[The browser tests cannot run: ${_web_missing}.]==])\n")
  add_test(NAME web_tools_missing COMMAND ${CMAKE_COMMAND} -P "${CMAKE_CURRENT_BINARY_DIR}/tools_missing.cmake")
  set_tests_properties(web_tools_missing PROPERTIES LABELS "web")
  return()
endif()

add_test(NAME web_page
         COMMAND "${NODE_EXECUTABLE}" --test "${CMAKE_CURRENT_SOURCE_DIR}/page.test.mjs"
         WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
# RUN_SERIAL: it measures the large-shape drag's frame rate, which another
# test running beside it on the same cores would halve.
set_tests_properties(web_page PROPERTIES
  LABELS "web" TIMEOUT 180 RUN_SERIAL TRUE
  ENVIRONMENT "DEFORM_SERVER=$<TARGET_FILE:deform-server>;DEFORM_WEB_DIR=${PROJECT_SOURCE_DIR}/web;DEFORM_SCREENSHOT_DIR=${CMAKE_BINARY_DIR}/web-screenshots;CHROMIUM=${CHROMIUM_EXECUTABLE}")

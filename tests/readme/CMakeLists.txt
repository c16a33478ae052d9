# The README's API examples (curl), run as written against the real server.
add_test(NAME "readme: the API examples run as written"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_examples.sh $<TARGET_FILE:deform-server>)
set_tests_properties("readme: the API examples run as written" PROPERTIES
  LABELS "readme" TIMEOUT 400)

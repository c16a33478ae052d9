# Test sources only; the libraries they test keep the build's flags.
add_compile_options(${DEFORM_TEST_COMPILE_OPTIONS})

# First: it defines deform_needs_postgres() for the others.
add_subdirectory(postgres)
add_subdirectory(core)
add_subdirectory(server)
add_subdirectory(schema)
add_subdirectory(web)
add_subdirectory(docker)
add_subdirectory(deploy)
add_subdirectory(readme)
add_subdirectory(audit)

# The bounded load test (bench/load_test.cpp, built with the benchmark
# programs): 32 clients drag 32 sessions of the real server for 30 s. It
# keeps both cores busy for the whole run, so it runs alone; `ctest -LE load`
# leaves it out.
if(TARGET deform_load)
  add_test(NAME "load: 32 clients for 30 s"
           COMMAND deform_load --clients 32 --duration 30 --server $<TARGET_FILE:deform-server>)
  set_tests_properties("load: 32 clients for 30 s" PROPERTIES
    LABELS "load" TIMEOUT 180 RUN_SERIAL TRUE)
endif()

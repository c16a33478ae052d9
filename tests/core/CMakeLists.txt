add_executable(core_tests
  arap_test.cpp
  arap_interpolation_test.cpp
  baselines_test.cpp
  bbw_test.cpp
  decimate_test.cpp
  handles_test.cpp
  lbs_test.cpp
  locator_test.cpp
  mesh_test.cpp
  mesh_io_test.cpp
  mls_test.cpp
  pins_test.cpp
  spd_solver_test.cpp
  two_step_arap_test.cpp
  test_support.cpp
)
target_link_libraries(core_tests PRIVATE deform_core Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(core_tests TEST_PREFIX "core: ")
target_compile_definitions(core_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# Tests that need pictures link OpenImageIO; they are few, in their own binary.
add_executable(core_image_tests
  heatmap_test.cpp
  image_test.cpp
  raster_test.cpp
)
target_link_libraries(core_image_tests PRIVATE deform_image Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(core_image_tests TEST_PREFIX "core image: ")
target_compile_definitions(core_image_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# Cut-out tracing and meshing (CGAL), decoding the pictures of data/.
add_executable(core_cutout_tests cutout_test.cpp)
target_link_libraries(core_cutout_tests PRIVATE deform_cutout deform_image Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(core_cutout_tests TEST_PREFIX "core cutout: ")
target_compile_definitions(core_cutout_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# The tests of core/, in folders that mirror its libraries.
add_executable(core_tests
  numeric/bisection_test.cpp
  numeric/fixed_rows_test.cpp
  numeric/spd_solver_test.cpp
  mesh/decimate_test.cpp
  mesh/delaunay_test.cpp
  mesh/locator_test.cpp
  mesh/mesh_test.cpp
  mesh/mesh_io_test.cpp
  mesh/pins_test.cpp
  mesh/reorder_test.cpp
  methods/arap_test.cpp
  methods/arap_pins_test.cpp
  methods/arap_curvature_test.cpp
  methods/arap_interpolation_test.cpp
  methods/baselines_test.cpp
  methods/mls_test.cpp
  methods/two_step_arap_test.cpp
  skinning/bbw_test.cpp
  skinning/handles_test.cpp
  skinning/lbs_test.cpp
  render/depth_test.cpp
  test_support.cpp
)
target_link_libraries(core_tests PRIVATE deform_core Catch2::Catch2WithMain deform_warnings
  $<TARGET_NAME_IF_EXISTS:deform_cholmod>)
# Each test case is one ctest test, run by its name. A name holding [, ] or ;
# breaks the CMake list of discovered names and joins its neighbours into one
# entry whose name matches no test case: -w NoTests makes that fail rather
# than pass having run nothing.
set(DEFORM_CATCH_ARGS -w NoTests)
catch_discover_tests(core_tests TEST_PREFIX "core: " EXTRA_ARGS ${DEFORM_CATCH_ARGS})
target_compile_definitions(core_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# Tests that need pictures link OpenImageIO; they are few, in their own binary.
add_executable(core_image_tests
  render/frames_test.cpp
  render/heatmap_test.cpp
  render/markers_test.cpp
  render/raster_test.cpp
  image/image_test.cpp
)
target_link_libraries(core_image_tests PRIVATE deform_render deform_image Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(core_image_tests TEST_PREFIX "core image: " EXTRA_ARGS ${DEFORM_CATCH_ARGS})
target_compile_definitions(core_image_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# Cut-out tracing and meshing (CGAL), decoding the pictures of data/.
add_executable(core_cutout_tests cutout/cutout_test.cpp)
target_link_libraries(core_cutout_tests PRIVATE deform_cutout deform_render deform_image Catch2::Catch2WithMain deform_warnings)
catch_discover_tests(core_cutout_tests TEST_PREFIX "core cutout: " EXTRA_ARGS ${DEFORM_CATCH_ARGS})
target_compile_definitions(core_cutout_tests PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")
deform_precompile_headers(core_tests ${DEFORM_PCH_EIGEN} <catch2/catch.hpp>)

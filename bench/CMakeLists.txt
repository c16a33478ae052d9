# What every bench program shares: timing, tables, flags, and the
# description of the machine (which asks OpenMP for its thread count, hence
# OpenMP here; the build type and flags are those of this configuration).
add_library(deform_bench_support STATIC bench_support.cpp)
target_include_directories(deform_bench_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_bench_support PUBLIC cxx_std_17)
target_link_libraries(deform_bench_support PRIVATE OpenMP::OpenMP_CXX deform_warnings)
string(TOUPPER "${CMAKE_BUILD_TYPE}" DEFORM_BUILD_TYPE_UPPER)
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${DEFORM_BUILD_TYPE_UPPER}}"
       DEFORM_BENCH_CXX_FLAGS)
target_compile_definitions(deform_bench_support PRIVATE
  DEFORM_BUILD_TYPE="$<CONFIG>"
  DEFORM_BUILD_FLAGS="${DEFORM_BENCH_CXX_FLAGS}"
  DEFORM_BUILD_SANITIZE="${DEFORM_SANITIZE}")

# deform-bench: the ARAP benchmark program (not a test). It measures the
# core solver against Eigen's SimplicialLDLT, times deform calls against a
# deform-server process, and, when Debian's libcgal-dev is installed, runs
# CGAL's Surface_mesh_deformation on the same problem.
add_executable(deform_bench
  arap_bench.cpp
  bar_problem.cpp
  http_bench.cpp
  http_client.cpp
  precompute_table.cpp
  server_process.cpp
  solver_bench.cpp
)
set_target_properties(deform_bench PROPERTIES OUTPUT_NAME deform-bench)
target_compile_features(deform_bench PRIVATE cxx_std_17)
target_link_libraries(deform_bench PRIVATE
  deform_bench_support deform_core deform_warnings nlohmann_json::nlohmann_json
  PkgConfig::HTTPLIB Threads::Threads)

# deform-drag-bench: an interactive drag replayed in-process on ArapDeformer:
# updates per second and how far each answer is from converged; and the same
# drag over binary HTTP against a deform-server process.
add_executable(deform_drag_bench
  drag_bench.cpp bar_problem.cpp drag_http.cpp http_client.cpp server_process.cpp)
set_target_properties(deform_drag_bench PROPERTIES OUTPUT_NAME deform-drag-bench)
target_compile_features(deform_drag_bench PRIVATE cxx_std_17)
target_link_libraries(deform_drag_bench PRIVATE
  deform_bench_support deform_core deform_warnings nlohmann_json::nlohmann_json
  PkgConfig::HTTPLIB Threads::Threads)

# deform-spd-bench: SpdSolver's two-column solve, sequential against the
# elimination tree's subtrees on OpenMP's threads.
add_executable(deform_spd_bench spd_bench.cpp solver_bench.cpp bar_problem.cpp)
set_target_properties(deform_spd_bench PROPERTIES OUTPUT_NAME deform-spd-bench)
target_compile_features(deform_spd_bench PRIVATE cxx_std_17)
target_link_libraries(deform_spd_bench PRIVATE
  deform_bench_support deform_core deform_warnings)

# deform-load: the bounded load test. Clients drag their own sessions on a
# deform-server process for a given time; it fails on any failed request or
# on resident memory growing in the second half of the run. Registered as a
# test (label "load") in tests/CMakeLists.txt.
add_executable(deform_load load_test.cpp bar_problem.cpp server_process.cpp)
set_target_properties(deform_load PROPERTIES OUTPUT_NAME deform-load)
target_compile_features(deform_load PRIVATE cxx_std_17)
target_link_libraries(deform_load PRIVATE
  deform_bench_support deform_core deform_warnings nlohmann_json::nlohmann_json
  PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(deform_load PRIVATE DEFORM_SERVER_BINARY="$<TARGET_FILE:deform-server>")
add_dependencies(deform_load deform-server)

# deform-skinning-bench: bounded biharmonic weights and LBS.
add_executable(deform_skinning_bench skinning_bench.cpp)
set_target_properties(deform_skinning_bench PROPERTIES OUTPUT_NAME deform-skinning-bench)
target_compile_features(deform_skinning_bench PRIVATE cxx_std_17)
target_link_libraries(deform_skinning_bench PRIVATE
  deform_bench_support deform_core deform_warnings)

# deform-methods-bench: ARAP interpolation, two-step ARAP, MLS (points and
# image warps on synthetic images, so no OpenImageIO) and the baselines.
add_executable(deform_methods_bench methods_bench.cpp bar_problem.cpp)
set_target_properties(deform_methods_bench PROPERTIES OUTPUT_NAME deform-methods-bench)
target_compile_features(deform_methods_bench PRIVATE cxx_std_17)
target_link_libraries(deform_methods_bench PRIVATE
  deform_bench_support deform_core deform_warnings)

# deform-cutout-bench: meshing pictures (and rendering them).
add_executable(deform_cutout_bench cutout_bench.cpp)
set_target_properties(deform_cutout_bench PROPERTIES OUTPUT_NAME deform-cutout-bench)
target_compile_features(deform_cutout_bench PRIVATE cxx_std_17)
target_link_libraries(deform_cutout_bench PRIVATE
  deform_bench_support deform_cutout deform_render deform_image deform_warnings)
target_compile_definitions(deform_cutout_bench PRIVATE DEFORM_REPO_DATA="${PROJECT_SOURCE_DIR}/data")

# deform-store-bench: per-change writes and start-up of the session store, in
# a directory and in PostgreSQL, against rewriting whole JSON files. libpq
# directly for the run's own database; the PostgreSQL server comes from
# tests/postgres/pg-server.sh unless --postgres names one.
if(NOT TARGET PkgConfig::LIBPQ)
  pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
endif()
add_executable(deform_store_bench store_bench.cpp postgres_scratch.cpp)
set_target_properties(deform_store_bench PROPERTIES OUTPUT_NAME deform-store-bench)
target_compile_features(deform_store_bench PRIVATE cxx_std_17)
target_link_libraries(deform_store_bench PRIVATE
  deform_bench_support deform_server_lib deform_core PkgConfig::LIBPQ Threads::Threads
  deform_warnings)
target_compile_definitions(deform_store_bench PRIVATE DEFORM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# deform-make-meshes: remakes the planar test meshes of data/ (disk.obj,
# bump-domain.obj) with the project's CGAL mesher; see data/README.md.
add_executable(deform_make_meshes make_meshes.cpp)
set_target_properties(deform_make_meshes PROPERTIES OUTPUT_NAME deform-make-meshes)
target_compile_features(deform_make_meshes PRIVATE cxx_std_17)
target_link_libraries(deform_make_meshes PRIVATE deform_bench_support deform_cutout deform_warnings)

# CGAL is optional and kept to one translation unit, so that its headers and
# definitions reach nothing else.
find_package(CGAL 5.5 QUIET)
if(CGAL_FOUND)
  add_library(deform_bench_cgal OBJECT cgal_bench.cpp)
  target_compile_features(deform_bench_cgal PRIVATE cxx_std_17)
  # CGAL's deformation package defaults to Eigen's solvers only with this.
  target_compile_definitions(deform_bench_cgal PRIVATE CGAL_EIGEN3_ENABLED)
  target_link_libraries(deform_bench_cgal PRIVATE CGAL::CGAL Eigen3::Eigen deform_core)
  target_link_libraries(deform_bench PRIVATE deform_bench_cgal)
  target_compile_definitions(deform_bench PRIVATE DEFORM_BENCH_HAVE_CGAL=1)
  message(STATUS "deform-bench: comparing with CGAL ${CGAL_VERSION}")
else()
  message(STATUS "deform-bench: CGAL not found, building without the CGAL comparison")
endif()
deform_precompile_headers(deform_bench ${DEFORM_PCH_EIGEN} <nlohmann/json.hpp>)
deform_precompile_headers(deform_drag_bench ${DEFORM_PCH_EIGEN} <nlohmann/json.hpp>)

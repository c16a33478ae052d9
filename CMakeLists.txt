cmake_minimum_required(VERSION 3.22)
project(deform VERSION 0.1.0 DESCRIPTION "Shape-preserving 2-D deformation service" LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DEFORM_BUILD_TESTS "Build the test suite" ON)
option(DEFORM_BUILD_BENCH "Build the benchmark programs" ON)
option(DEFORM_USE_CHOLMOD "Use SuiteSparse CHOLMOD's fill-reducing ordering when found" ON)
option(DEFORM_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
set(DEFORM_SANITIZE "" CACHE STRING
    "Sanitizers for every target, as -fsanitize takes them (e.g. address,undefined); empty for none")
set(DEFORM_TEST_COMPILE_OPTIONS "" CACHE STRING
    "Extra compile options for the test sources only (e.g. -O0 for a faster sanitizer build)")

find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(nlohmann_json 3.11 REQUIRED CONFIG)
find_package(spdlog 1.10 REQUIRED CONFIG)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# cpp-httplib ships no CMake config; its .pc carries the defines matching the .so.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib>=0.11)

if(DEFORM_USE_CHOLMOD)
  find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
  find_library(CHOLMOD_LIBRARY cholmod)
  find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig)
  if(CHOLMOD_INCLUDE_DIR AND CHOLMOD_LIBRARY AND SUITESPARSECONFIG_LIBRARY)
    add_library(deform_cholmod INTERFACE)
    target_include_directories(deform_cholmod INTERFACE ${CHOLMOD_INCLUDE_DIR})
    target_link_libraries(deform_cholmod INTERFACE ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})
    target_compile_definitions(deform_cholmod INTERFACE DEFORM_HAVE_CHOLMOD=1)
    message(STATUS "CHOLMOD: ${CHOLMOD_LIBRARY}")
  else()
    message(STATUS "CHOLMOD not found: using Eigen's AMD ordering")
  endif()
endif()

# Warnings for the project's own targets.
add_library(deform_warnings INTERFACE)
target_compile_options(deform_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-sign-compare)

# Precompiled third-party headers per target: Eigen, JSON, spdlog's fmt and
# Catch are parsed again by every file otherwise; a clean build on 2 cores
# is about 16% faster with them (docs/development.md).
option(DEFORM_PRECOMPILE_HEADERS "Precompile the heavy third-party headers of each target" ON)
set(DEFORM_PCH_EIGEN <Eigen/Core> <Eigen/SparseCore> <Eigen/Dense>
    <algorithm> <cmath> <cstdint> <memory> <optional> <string> <utility> <vector>)
function(deform_precompile_headers target)
  if(DEFORM_PRECOMPILE_HEADERS)
    target_precompile_headers(${target} PRIVATE ${ARGN})
  endif()
endfunction()

# Every target is instrumented, and the first report aborts the process, so
# that a sanitizer finding fails the test that triggered it.
if(DEFORM_SANITIZE)
  add_compile_options(-fsanitize=${DEFORM_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${DEFORM_SANITIZE})
endif()

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)

if(DEFORM_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(DEFORM_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

if(DEFORM_BUILD_TESTS)
  enable_testing()
  find_package(Catch2 2.13 REQUIRED CONFIG)
  include(Catch)
  add_subdirectory(tests)
endif()

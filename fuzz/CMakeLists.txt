# libFuzzer targets for the parsers that read what clients send: the JSON
# payloads and query parameters of proto/, the OBJ and OFF readers with mesh
# validation, the image decoder, and the HTTP request parser with the
# multipart splitter. Built with clang only, normally in the
# sanitizer tree (-DDEFORM_SANITIZE=address,undefined); the parser sources
# they exercise also carry the coverage instrumentation that guides the
# fuzzer. scripts/deform.sh fuzz builds and runs them over fuzz/corpus/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DEFORM_BUILD_FUZZERS needs clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++-14, not ${CMAKE_CXX_COMPILER_ID}")
endif()
if(NOT DEFORM_SANITIZE)
  message(WARNING "Fuzzers without -DDEFORM_SANITIZE=address,undefined find crashes and "
                  "uncaught exceptions only, not memory errors or undefined behaviour")
endif()

# Coverage for the fuzzer's guidance, in the sources of what is fuzzed only:
# the numerics, which the sanitized tests also run, stay without the
# comparison hooks.
# (Relative paths would name files of this folder, hence absolute ones.)
# Their own flags differ from their target's precompiled header, so they
# are compiled without it.
# A source's properties are set in the folder of the target that builds it.
foreach(fuzzed mesh/mesh.cpp mesh/mesh_io.cpp image/image.cpp)
  get_filename_component(folder "${PROJECT_SOURCE_DIR}/core/${fuzzed}" DIRECTORY)
  set_source_files_properties("${PROJECT_SOURCE_DIR}/core/${fuzzed}"
    DIRECTORY "${folder}" PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link SKIP_PRECOMPILE_HEADERS ON)
endforeach()
get_target_property(DEFORM_PROTO_SOURCES deform_proto SOURCES)
list(FILTER DEFORM_PROTO_SOURCES INCLUDE REGEX "^[^/]")
list(TRANSFORM DEFORM_PROTO_SOURCES PREPEND "${PROJECT_SOURCE_DIR}/proto/")
set_source_files_properties(${DEFORM_PROTO_SOURCES}
  DIRECTORY "${PROJECT_SOURCE_DIR}/proto" PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link SKIP_PRECOMPILE_HEADERS ON)

function(deform_add_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARGN} deform_warnings)
endfunction()

deform_add_fuzzer(fuzz_json deform_proto deform_core)
# The table of deform methods, which the deform request parser is given.
target_sources(fuzz_json PRIVATE "${PROJECT_SOURCE_DIR}/server/methods.cpp")
target_include_directories(fuzz_json PRIVATE "${PROJECT_SOURCE_DIR}")
deform_add_fuzzer(fuzz_mesh_text deform_core)
deform_add_fuzzer(fuzz_image deform_image)
# The parser's sources compiled in, with the fuzzer's coverage: the
# server library would bring the whole service along.
deform_add_fuzzer(fuzz_http)
target_sources(fuzz_http PRIVATE "${PROJECT_SOURCE_DIR}/server/http_parser.cpp"
                                 "${PROJECT_SOURCE_DIR}/server/http/target.cpp"
                                 "${PROJECT_SOURCE_DIR}/server/multipart.cpp")
target_include_directories(fuzz_http PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_features(fuzz_http PRIVATE cxx_std_17)

add_custom_target(fuzzers DEPENDS fuzz_json fuzz_mesh_text fuzz_image fuzz_http)

# Wire format: JSON and binary payloads ↔ core types, the error shape, and the
# OpenAPI document with its schemas. No HTTP, no logging.

# Embed proto/openapi.json and proto/schemas/*.json as string literals.
# The schema set is globbed so that a new schema is picked up on the next
# build; editing any of the files re-runs this step.
file(GLOB DEFORM_SCHEMA_FILES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/schemas/*.json")
list(SORT DEFORM_SCHEMA_FILES)
set(DEFORM_DOCUMENT_FILES "${CMAKE_CURRENT_SOURCE_DIR}/openapi.json" ${DEFORM_SCHEMA_FILES})
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DEFORM_DOCUMENT_FILES})

set(DEFORM_EMBEDDED_DOCUMENT_ENTRIES "")
foreach(file IN LISTS DEFORM_DOCUMENT_FILES)
  if(NOT EXISTS "${file}")
    message(FATAL_ERROR "missing API document ${file}")
  endif()
  file(RELATIVE_PATH name "${CMAKE_CURRENT_SOURCE_DIR}" "${file}")
  file(READ "${file}" text)
  string(FIND "${text}" ")deform_document\"" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "${file} contains the raw-string delimiter used to embed it")
  endif()
  string(APPEND DEFORM_EMBEDDED_DOCUMENT_ENTRIES
         "    {\"${name}\"sv, R\"deform_document(${text})deform_document\"sv},\n")
endforeach()
configure_file(embedded_documents.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/embedded_documents.cpp" @ONLY)
# The OpenAPI document is one literal of about 78 KB, past the 64 KB that the
# standard asks compilers to support and that -Wpedantic warns about; GCC and
# Clang both take it.
set_source_files_properties("${CMAKE_CURRENT_BINARY_DIR}/embedded_documents.cpp"
                            PROPERTIES COMPILE_OPTIONS -Wno-overlength-strings)

add_library(deform_proto STATIC
  binary.cpp
  binary_reply.cpp
  codec.cpp
  documents.cpp
  errors.cpp
  image_codec.cpp
  json_fields.cpp
  json_text.cpp
  pose_codec.cpp
  skinning_codec.cpp
  "${CMAKE_CURRENT_BINARY_DIR}/embedded_documents.cpp"
)
target_include_directories(deform_proto PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_proto PUBLIC cxx_std_17)
target_link_libraries(deform_proto
  PUBLIC deform_core nlohmann_json::nlohmann_json
  PRIVATE deform_warnings)
deform_precompile_headers(deform_proto ${DEFORM_PCH_EIGEN} <nlohmann/json.hpp>)

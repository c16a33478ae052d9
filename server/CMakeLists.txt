# prometheus-cpp's core library only (registry, metric families, text
# serializer): the server's own HTTP front answers GET /metrics. Debian's
# package ships no version file, so no version is asked for.
find_package(prometheus-cpp CONFIG REQUIRED)

# libpq for the PostgreSQL medium (store/pg_medium.cpp); its headers stay
# inside the library's sources.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

# Sessions, routes, the store and the HTTP front; everything but main() is in
# deform_server_lib so that tests link it.
add_library(deform_server_lib STATIC
  api/deform.cpp
  api/guard.cpp
  api/meta.cpp
  api/poses.cpp
  api/render.cpp
  api/shapes.cpp
  api/skinning.cpp
  app.cpp
  config.cpp
  http/connection.cpp
  http/heap_trimmer.cpp
  http/message.cpp
  http/negotiation.cpp
  http/reactor.cpp
  http/replies.cpp
  http/router.cpp
  http/server.cpp
  http/target.cpp
  http/workers.cpp
  http_parser.cpp
  jobs.cpp
  logging.cpp
  methods.cpp
  metrics.cpp
  multipart.cpp
  session.cpp
  session_errors.cpp
  session_file.cpp
  session_store.cpp
  skinning.cpp
  static_files.cpp
  store/blob.cpp
  store/expiry.cpp
  store/file_medium.cpp
  store/file_medium_io.cpp
  store/file_medium_upkeep.cpp
  store/flusher.cpp
  store/legacy_sessions.cpp
  store/memory_budget.cpp
  store/part_text.cpp
  store/pg_connection.cpp
  store/pg_medium.cpp
  store/restore_session.cpp
  store/store.cpp
  weights_service.cpp
)
target_include_directories(deform_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_server_lib PUBLIC cxx_std_17)
target_link_libraries(deform_server_lib
  PUBLIC deform_core deform_proto Threads::Threads
  PRIVATE deform_image deform_cutout spdlog::spdlog prometheus-cpp::core PkgConfig::LIBPQ
    deform_warnings)
target_compile_definitions(deform_server_lib PRIVATE DEFORM_VERSION="${PROJECT_VERSION}")
# The checkout's path reaches one file only, so that the other objects are the
# same in every checkout and a compiler cache serves them to another
# (scripts/container-test.sh lends the host's ccache to the image build).
set_source_files_properties(config.cpp PROPERTIES
  COMPILE_DEFINITIONS DEFORM_DEFAULT_WEB_DIR="${PROJECT_SOURCE_DIR}/web")

add_executable(deform-server main.cpp)
target_link_libraries(deform-server PRIVATE deform_server_lib spdlog::spdlog deform_warnings)
deform_precompile_headers(deform_server_lib ${DEFORM_PCH_EIGEN} <nlohmann/json.hpp> <spdlog/spdlog.h>
  <chrono> <functional> <map> <mutex> <string_view>)

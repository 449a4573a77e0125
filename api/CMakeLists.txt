# semmap::api — HTTP routes, validation, JSON codecs, error mapping, viewer static files.
add_library(semmap_api STATIC)
add_library(semmap::api ALIAS semmap_api)
target_include_directories(semmap_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_api
  PUBLIC semmap::mapstore semmap::pipeline PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
  PRIVATE opencv_imgcodecs Threads::Threads semmap_warnings)
target_compile_definitions(semmap_api PRIVATE SEMMAP_WEB_DIR="${PROJECT_SOURCE_DIR}/web"
                                              SEMMAP_VERSION="${PROJECT_VERSION}")

target_sources(semmap_api PRIVATE
  auth.cpp
  base64.cpp
  endpoints.cpp
  errors.cpp
  export_files.cpp
  fd_parker.cpp
  frame_codec.cpp
  guarded_server.cpp
  json_codec.cpp
  json_writer.cpp
  metrics.cpp
  query.cpp
  request_head.cpp
  rate_governor.cpp
  request_pacer.cpp
  server.cpp
)

semmap_add_test_suite(semmap_api_tests LIBS semmap::api)
target_sources(semmap_api_tests PRIVATE
  map_fixture.cpp
  raw_client.cpp
  auth_test.cpp
  base64_test.cpp
  endpoints_test.cpp
  errors_test.cpp
  export_files_test.cpp
  frame_codec_test.cpp
  guarded_server_test.cpp
  rate_governor_test.cpp
  request_pacer_test.cpp
  json_writer_test.cpp
  json_codec_test.cpp
  metrics_test.cpp
  query_test.cpp
  request_head_test.cpp
  server_test.cpp
)
target_link_libraries(semmap_api_tests PRIVATE opencv_imgcodecs)

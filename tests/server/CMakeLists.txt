# End-to-end tests of the executables (semmap CLI, semmapd) and cross-module regressions.
# Tests find the executables through $SEMMAP_BUILD_DIR (set by ctest) as
# $SEMMAP_BUILD_DIR/server/semmap and .../server/semmapd.
semmap_add_test_suite(semmap_server_tests LIBS semmap::mapstore semmap::drivers semmap::pipeline)
add_dependencies(semmap_server_tests semmap)

# learning: eval regression on a recorded log against a committed baseline
target_sources(semmap_server_tests PRIVATE
  eval_regression_test.cpp
  eval_places_test.cpp
  eval_map_test.cpp
  train_cli_test.cpp
  label_cli_test.cpp
  calibrate_cli_test.cpp
)
target_link_libraries(semmap_server_tests PRIVATE nlohmann_json::nlohmann_json)

# map store: SIGKILL crash test of ingest, CLI query/export
target_sources(semmap_server_tests PRIVATE
  ingest_crash_test.cpp
  ingest_resume_test.cpp
  query_cli_test.cpp
  kitti_fusion_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/mapstore/street_scene.cpp
)

# server: semmapd end-to-end (live source, queries, SIGTERM, reopen)
target_sources(semmap_server_tests PRIVATE
  daemon_test.cpp
  semmapd_e2e_test.cpp
  thread_sched_test.cpp
)
target_link_libraries(semmap_server_tests PRIVATE semmap_daemon semmap::api opencv_imgcodecs)
add_dependencies(semmap_server_tests semmapd)

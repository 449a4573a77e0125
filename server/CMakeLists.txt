# Executables: `semmap` (CLI, one binary with subcommands) and `semmapd` (daemon).
# Subcommands register themselves from their own cmd_*.cpp; each block below belongs to one area.
add_library(semmap_cli_core STATIC cli.cpp)
target_include_directories(semmap_cli_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_cli_core PUBLIC semmap::pipeline semmap::mapstore PRIVATE semmap_warnings)

add_executable(semmap main.cpp)
target_link_libraries(semmap PRIVATE semmap_cli_core semmap_warnings)

# drivers commands: inspect, render, record
target_sources(semmap PRIVATE
  cmd_inspect.cpp
  cmd_record.cpp
  cmd_render.cpp
)
target_link_libraries(semmap PRIVATE semmap::drivers nlohmann_json::nlohmann_json)

# pipeline commands: train, eval, eval-places, label
target_sources(semmap PRIVATE
  training_run.cpp
  scoring_run.cpp
  cmd_train.cpp
  cmd_eval.cpp
  cmd_eval_places.cpp
  cmd_label.cpp
)

# map commands: ingest, query, export, map-info, eval-map
target_sources(semmap PRIVATE
  cmd_eval_map.cpp
  cmd_ingest.cpp
  cmd_query.cpp
  cmd_export.cpp
  cmd_map_info.cpp
)
target_link_libraries(semmap PRIVATE semmap::mapstore semmap::drivers)

# server: serve (semmapd)
add_library(semmap_daemon STATIC daemon.cpp thread_sched.cpp)
target_link_libraries(semmap_daemon
  PUBLIC semmap_cli_core semmap::api semmap::mapstore semmap::pipeline
  PRIVATE semmap::drivers nlohmann_json::nlohmann_json Threads::Threads semmap_warnings)
target_sources(semmap PRIVATE
  cmd_serve.cpp
)
target_link_libraries(semmap PRIVATE semmap_daemon)
add_executable(semmapd semmapd.cpp)
target_link_libraries(semmapd PRIVATE semmap_daemon semmap_warnings)

# calibration: calibrate
target_sources(semmap PRIVATE
  cmd_calibrate.cpp
)

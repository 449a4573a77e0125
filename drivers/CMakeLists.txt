# semmap::drivers — datasets and logs into Frames; GPS/INS → poses; synthetic scenes.
add_library(semmap_drivers STATIC)
add_library(semmap::drivers ALIAS semmap_drivers)
target_include_directories(semmap_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_drivers
  PUBLIC semmap::pipeline
  PRIVATE opencv_imgcodecs PkgConfig::GEOGRAPHICLIB Threads::Threads semmap_warnings)

# real datasets, point clouds, logs, format detection
target_sources(semmap_drivers PRIVATE
)

# synthetic street scenes (sim:street)
target_sources(semmap_drivers PRIVATE
)

# synthetic calibration-target scenes (sim:target)
target_sources(semmap_drivers PRIVATE
)

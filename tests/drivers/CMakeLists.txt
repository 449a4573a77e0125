semmap_add_test_suite(semmap_drivers_tests LIBS semmap::drivers)

# real datasets, point clouds, logs, malformed-input suite
target_sources(semmap_drivers_tests PRIVATE
)

# synthetic street scenes
target_sources(semmap_drivers_tests PRIVATE
)

# synthetic calibration-target scenes
target_sources(semmap_drivers_tests PRIVATE
)

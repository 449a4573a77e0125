semmap_add_test_suite(semmap_drivers_tests LIBS semmap::drivers)

# real datasets, point clouds, logs, malformed-input suite
target_sources(semmap_drivers_tests PRIVATE
  dataset_files_test.cpp
  extrinsic_test.cpp
  kitti_calib_test.cpp
  kitti_object_test.cpp
  kitti_odometry_test.cpp
  kitti_raw_test.cpp
  kitti_scan_test.cpp
  label_images_test.cpp
  label_maps_test.cpp
  log_format_test.cpp
  overlay_test.cpp
  oxts_test.cpp
  pointcloud_io_test.cpp
  pointcloud_source_test.cpp
  source_test.cpp
)

# synthetic street scenes
target_sources(semmap_drivers_tests PRIVATE
  sim_centreline_test.cpp
  sim_gps_ins_test.cpp
  sim_lidar_test.cpp
  sim_materials_test.cpp
  sim_primitives_test.cpp
  sim_random_test.cpp
  sim_render_test.cpp
  sim_scene_test.cpp
  sim_street_scene_test.cpp
  sim_street_test.cpp
  sim_uri_test.cpp
)

# synthetic calibration-target scenes
target_sources(semmap_drivers_tests PRIVATE
  sim_target_test.cpp
)

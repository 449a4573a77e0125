semmap_add_test_suite(semmap_pipeline_tests
  SOURCES
    class_set_test.cpp
    camera_test.cpp
    enu_frame_test.cpp
  LIBS semmap::pipeline)

# perception front: planes, projection, features, vote, labeller
target_sources(semmap_pipeline_tests PRIVATE
  planes_test.cpp
  projection_test.cpp
  appearance_test.cpp
  features_test.cpp
  segmentation_test.cpp
  fh_segmentation_test.cpp
  radix_sort_test.cpp
  vote_test.cpp
  labeller_test.cpp
)
# The real-frame labeller test reads KITTI through the production driver.
target_link_libraries(semmap_pipeline_tests PRIVATE semmap::drivers)
# fh_segmentation_test compares with OpenCV's implementation.
target_link_libraries(semmap_pipeline_tests PRIVATE opencv_ximgproc opencv_imgcodecs)

# learning: ground split, svm, platt, model, metrics
target_sources(semmap_pipeline_tests PRIVATE
  ground_split_test.cpp
  platt_test.cpp
  svm_test.cpp
  crc32_test.cpp
  model_test.cpp
  training_test.cpp
  metrics_test.cpp
)
target_link_libraries(semmap_pipeline_tests PRIVATE semmap_libsvm)

# calibration (the drift test opens real KITTI frames through drivers' openSource)
target_sources(semmap_pipeline_tests PRIVATE
  calib_target_test.cpp
  calib_least_squares_test.cpp
  calib_rigid_fit_test.cpp
  calib_corner_refine_test.cpp
  calib_scan_rings_test.cpp
  calib_laser_target_test.cpp
  calib_image_target_test.cpp
  calib_target_calibration_test.cpp
  calib_extrinsic_error_test.cpp
  calib_edge_alignment_test.cpp
  calib_drift_refine_test.cpp
  calib_sweep_motion_test.cpp
)
target_link_libraries(semmap_pipeline_tests PRIVATE semmap::drivers)

# semmap::pipeline — perception types and algorithms, training, metrics. Pure: no files,
# sockets, SQL or logging.
add_library(semmap_pipeline STATIC)
add_library(semmap::pipeline ALIAS semmap_pipeline)
target_include_directories(semmap_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_pipeline
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE opencv_ximgproc opencv_features2d semmap_libsvm PkgConfig::GEOGRAPHICLIB ZLIB::ZLIB Threads::Threads semmap_warnings)

# core types
target_sources(semmap_pipeline PRIVATE
  class_set.cpp
  camera.cpp
  enu_frame.cpp
)

# perception front: planes, projection, features, segmentation + vote, labeller
target_sources(semmap_pipeline PRIVATE
  features.cpp
  planes.cpp
  projection.cpp
  appearance.cpp
  segmentation.cpp
  fh_segmentation.cpp
  vote.cpp
  labeller.cpp
)

# learning: ground split, SVM bank, Platt, model file, training, metrics
target_sources(semmap_pipeline PRIVATE
  ground_split.cpp
  platt.cpp
  svm.cpp
  crc32.cpp
  model.cpp
  training.cpp
  metrics.cpp
  plots.cpp
  frame_scoring.cpp
  vote_tuning.cpp
  pooling_tuning.cpp
)

# calibration: camera-lidar target calibration and drift check
target_sources(semmap_pipeline PRIVATE
  calib/target.cpp
  calib/least_squares.cpp
  calib/rigid_fit.cpp
  calib/corner_refine.cpp
  calib/scan_rings.cpp
  calib/laser_target.cpp
  calib/image_target.cpp
  calib/target_calibration.cpp
  calib/extrinsic_error.cpp
  calib/edge_alignment.cpp
  calib/drift_refine.cpp
  calib/sweep_motion.cpp
)

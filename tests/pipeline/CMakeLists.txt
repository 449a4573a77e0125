semmap_add_test_suite(semmap_pipeline_tests
  SOURCES
    class_set_test.cpp
    camera_test.cpp
  LIBS semmap::pipeline)

# perception front: planes, projection, features, vote, labeller
target_sources(semmap_pipeline_tests PRIVATE
  planes_test.cpp
  projection_test.cpp
  appearance_test.cpp
  features_test.cpp
  segmentation_test.cpp
  vote_test.cpp
  labeller_test.cpp
)
# The real-frame labeller test reads KITTI through the production driver.
target_link_libraries(semmap_pipeline_tests PRIVATE semmap::drivers)

# learning: ground split, svm, platt, model, metrics
target_sources(semmap_pipeline_tests PRIVATE
  ground_split_test.cpp
  platt_test.cpp
  svm_test.cpp
  model_test.cpp
  training_test.cpp
  metrics_test.cpp
)
target_link_libraries(semmap_pipeline_tests PRIVATE semmap_libsvm)

# calibration
target_sources(semmap_pipeline_tests PRIVATE
)

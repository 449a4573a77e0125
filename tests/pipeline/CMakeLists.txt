semmap_add_test_suite(semmap_pipeline_tests
  SOURCES
    class_set_test.cpp
    camera_test.cpp
  LIBS semmap::pipeline)

# perception front: planes, projection, features, vote, labeller
target_sources(semmap_pipeline_tests PRIVATE
)

# learning: ground split, svm, platt, model, metrics
target_sources(semmap_pipeline_tests PRIVATE
)

# calibration
target_sources(semmap_pipeline_tests PRIVATE
)

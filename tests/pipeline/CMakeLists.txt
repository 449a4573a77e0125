semmap_add_test_suite(semmap_pipeline_tests
  SOURCES
    class_set_test.cpp
    camera_test.cpp
    # perception front
    # learning
    # calibration
  LIBS semmap::pipeline)

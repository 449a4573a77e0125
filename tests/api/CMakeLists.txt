semmap_add_test_suite(semmap_api_tests LIBS semmap::api)
target_sources(semmap_api_tests PRIVATE
  auth_test.cpp
)

semmap_add_test_suite(semmap_mapstore_tests LIBS semmap::mapstore)
target_sources(semmap_mapstore_tests PRIVATE
  street_scene.cpp
  fusion_test.cpp
  semantic_map_test.cpp
)

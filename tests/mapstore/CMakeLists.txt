semmap_add_test_suite(semmap_mapstore_tests LIBS semmap::mapstore nlohmann_json::nlohmann_json)
target_sources(semmap_mapstore_tests PRIVATE
  street_scene.cpp
  export_test.cpp
  frame_voxels_test.cpp
  fusion_test.cpp
  regions_test.cpp
  semantic_map_test.cpp
  semantic_octree_test.cpp
  sqlite_test.cpp
  store_test.cpp
  tile_test.cpp
  tile_snapshot_test.cpp
  voxel_grid_test.cpp
)

# semmap::mapstore — the semantic map: voxels, tiles, fusion, SQLite persistence, queries, export.
add_library(semmap_mapstore STATIC)
add_library(semmap::mapstore ALIAS semmap_mapstore)
target_include_directories(semmap_mapstore PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_mapstore
  PUBLIC semmap::pipeline semmap_octomap
  PRIVATE SQLite::SQLite3 opencv_imgcodecs Threads::Threads semmap_warnings)

target_sources(semmap_mapstore PRIVATE
  fusion.cpp
  semantic_octree.cpp
  voxel_grid.cpp
  frame_voxels.cpp
  sqlite.cpp
  store.cpp
  tile.cpp
  tile_snapshot.cpp
  semantic_map.cpp
  regions.cpp
  export.cpp
)

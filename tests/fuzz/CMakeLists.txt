# libFuzzer targets, one executable fuzz_<name> per reader of outside data (scripts/fuzz builds
# and runs them; docs in the header of each fuzz_<name>.cpp). Configured only with SEMMAP_FUZZ=ON,
# where the top-level CMakeLists.txt instruments every target with ASan + UBSan + coverage;
# here the fuzz executables add libFuzzer's main().

# semmap_add_fuzz_target(<name> LIBS <targets...>): fuzz_<name> from fuzz_<name>.cpp.
function(semmap_add_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS} semmap_warnings)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

# drivers: KITTI scans, labels, calibration, OXTS; point clouds; semmap logs
semmap_add_fuzz_target(velodyne_bin LIBS semmap::drivers)
semmap_add_fuzz_target(semantic_kitti_label LIBS semmap::drivers)
semmap_add_fuzz_target(kitti_calib LIBS semmap::drivers)
semmap_add_fuzz_target(oxts LIBS semmap::drivers)
semmap_add_fuzz_target(pcd LIBS semmap::drivers)
semmap_add_fuzz_target(ply LIBS semmap::drivers)
semmap_add_fuzz_target(semmap_log LIBS semmap::drivers)

# pipeline: model files
semmap_add_fuzz_target(model LIBS semmap::pipeline)

# mapstore: frame records and tiles read back from a map
semmap_add_fuzz_target(frame_voxels LIBS semmap::mapstore)
semmap_add_fuzz_target(tile LIBS semmap::mapstore)
semmap_add_fuzz_target(tile_stats LIBS semmap::mapstore)

# api: request heads, GET query strings, POST /v1/frames bodies
semmap_add_fuzz_target(request_head LIBS semmap::api)
semmap_add_fuzz_target(query LIBS semmap::api)
semmap_add_fuzz_target(frame_json LIBS semmap::api)
semmap_add_fuzz_target(frame_parts LIBS semmap::api)

# The seed corpora in tests/fuzz/corpus/<name>/, from the fixtures in tests/data and the
# project's own writers: `fuzz_make_seeds tests/fuzz/corpus` after a format changes.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_include_directories(fuzz_make_seeds PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(fuzz_make_seeds PRIVATE SEMMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(fuzz_make_seeds PRIVATE semmap::drivers semmap::mapstore semmap::api opencv_imgcodecs
                                              semmap_warnings)
target_link_options(fuzz_make_seeds PRIVATE -fsanitize=address,undefined)

# Google Benchmark suites and end-to-end timing. Run: build/bench/<name> (see README, "Measured").
# semmap_add_bench(<name> SOURCES <files...> LIBS <targets...>)
function(semmap_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE benchmark::benchmark ${ARG_LIBS} semmap_warnings)
  target_compile_definitions(${name} PRIVATE SEMMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

# perception front: Labeller::label and its stages on a real KITTI raw frame
semmap_add_bench(semmap_labeller_bench SOURCES labeller_bench.cpp LIBS semmap::pipeline semmap::drivers)

# synthetic street scenes: ms per sim:street frame (lidar + camera), opening a 1 km drive
semmap_add_bench(semmap_sim_bench SOURCES sim_bench.cpp LIBS semmap::drivers)

# map store: integrate (endpoints / ray cast vs octomap), 1 km nearest latency and memory, fusion report
semmap_add_bench(semmap_mapstore_bench SOURCES mapstore_bench.cpp ${PROJECT_SOURCE_DIR}/tests/mapstore/street_scene.cpp
                 LIBS semmap::mapstore semmap::drivers)

# learning: SVM evaluation, libsvm vs dense exact vs reduced-set fast (points/s)
semmap_add_bench(semmap_svm_bench SOURCES svm_bench.cpp LIBS semmap::pipeline)

# One gtest executable per module, mirroring the source folders. Tests that need the real
# datasets find them in ../shared/data (or $SEMMAP_SHARED_DATA) and skip with a clear message
# when they are absent.
add_library(semmap_test_common STATIC common/test_data.cpp)
target_include_directories(semmap_test_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_test_common PUBLIC GTest::gtest semmap::pipeline)
target_compile_definitions(semmap_test_common PRIVATE
  SEMMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SEMMAP_DEFAULT_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")

# semmap_add_test_suite(<name> [SOURCES <files...>] LIBS <targets...>); more sources may be
# added afterwards with target_sources(<name> PRIVATE ...).
function(semmap_add_test_suite name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE semmap_test_common GTest::gtest_main ${ARG_LIBS} semmap_warnings)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "SEMMAP_BUILD_DIR=${PROJECT_BINARY_DIR}")
endfunction()

add_subdirectory(pipeline)
# Enable each once it has sources:
add_subdirectory(drivers)
add_subdirectory(mapstore)
add_subdirectory(api)
add_subdirectory(server)

cmake_minimum_required(VERSION 3.25)
project(semmap VERSION 0.1.0 LANGUAGES C CXX)

# semmap: semantic mapping server for mobile robots in cities.
# One library target per folder (see docs/DESIGN.md): semmap::pipeline, semmap::drivers,
# semmap::mapstore, semmap::api; executables in server/; tests and benchmarks in the same tree.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SEMMAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SEMMAP_BUILD_BENCH "Build the Google Benchmark suites" ON)
# Code for the CPU that builds it (AVX2 / FMA where it has them): the fast kernel's float GEMM is
# ~2.3x faster, a KITTI frame labels in ~0.7x the time (README, "Measured"). Turn it off for
# binaries that must run on other, older x86-64 CPUs. Eigen's alignment is pinned to 16 bytes
# either way, so every translation unit — ours and the Debian-built PCL and OpenCV — agrees on the
# layout of fixed-size Eigen members and on how aligned heap blocks are freed. (A ccache directory
# shared between machines of different CPUs would mix their objects: keep it per machine, as
# scripts/build does.) The flags go into CMAKE_CXX_FLAGS so that they precede every target's own.
option(SEMMAP_NATIVE "Optimise for the build machine's CPU (-march=native)" ON)
set(SEMMAP_CPU_FLAGS "-DEIGEN_MAX_ALIGN_BYTES=16 -DEIGEN_MAX_STATIC_ALIGN_BYTES=16")
if(SEMMAP_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native SEMMAP_HAS_MARCH_NATIVE)
  if(SEMMAP_HAS_MARCH_NATIVE)
    set(SEMMAP_CPU_FLAGS "-march=native ${SEMMAP_CPU_FLAGS}")
  endif()
endif()
string(APPEND CMAKE_CXX_FLAGS " ${SEMMAP_CPU_FLAGS}")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d ximgproc)
find_package(octomap REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(GEOGRAPHICLIB REQUIRED IMPORTED_TARGET geographiclib)
find_path(LIBSVM_INCLUDE_DIR svm.h PATH_SUFFIXES libsvm REQUIRED)
find_library(LIBSVM_LIBRARY svm REQUIRED)
add_library(semmap_libsvm INTERFACE)
target_include_directories(semmap_libsvm SYSTEM INTERFACE ${LIBSVM_INCLUDE_DIR})
target_link_libraries(semmap_libsvm INTERFACE ${LIBSVM_LIBRARY})
add_library(semmap_octomap INTERFACE)
target_include_directories(semmap_octomap SYSTEM INTERFACE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(semmap_octomap INTERFACE ${OCTOMAP_LIBRARIES})
# PCL is heavy: only drivers/pointcloud_io.cpp includes it (see drivers/CMakeLists.txt).
find_package(PCL 1.10 REQUIRED COMPONENTS common io)

# Warnings for our code only (dependencies come in as SYSTEM includes).
add_library(semmap_warnings INTERFACE)
target_compile_options(semmap_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-deprecated-enum-enum-conversion)
# GCC 12's AVX-512 intrinsic headers make "undefined" vectors by initialising them from
# themselves (_mm512_undefined_*), which -Wmaybe-uninitialized reports at every inlined use
# under -march=native: ~1,000 false positives a build (GCC bug 105593, fixed in GCC 13). Off for
# that compiler with that flag only, so that a real warning is seen.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13 AND SEMMAP_HAS_MARCH_NATIVE)
  target_compile_options(semmap_warnings INTERFACE -Wno-maybe-uninitialized)
endif()

# libFuzzer targets for every reader of outside data (tests/fuzz, run by scripts/fuzz). Every
# target below is compiled with coverage instrumentation and ASan + UBSan, so a finding inside
# library code is caught where it happens; only the fuzz executables link libFuzzer's main().
# Configure a separate tree with SEMMAP_BUILD_TESTS / SEMMAP_BUILD_BENCH off (scripts/fuzz does).
option(SEMMAP_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
if(SEMMAP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SEMMAP_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
endif()

add_subdirectory(pipeline)
add_subdirectory(drivers)
add_subdirectory(mapstore)
add_subdirectory(api)
if(SEMMAP_FUZZ)
  add_subdirectory(tests/fuzz)  # server/'s executables are not fuzzed: not built in this tree
else()
  add_subdirectory(server)
endif()

if(SEMMAP_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(SEMMAP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

// Fuzz target: KITTI Velodyne scans, `*.bin` (drivers/kitti_scan.hpp decodeVelodyneScan).
#include <cstddef>
#include <cstdint>

#include "drivers/kitti_scan.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const semmap::PointMatrix points = semmap::decodeVelodyneScan({data, size}, "fuzz.bin");
    // An accepted scan is every byte of the file, as finite x, y, z, reflectance.
    FUZZ_CHECK(points.cols() == 4 && static_cast<std::size_t>(points.rows()) * 16 == size);
    FUZZ_CHECK(points.allFinite());
  } catch (const semmap::Error&) {
  }
  return 0;
}

// Fuzz target: PLY point clouds (drivers/pointcloud_io.hpp loadPointCloud, which picks the
// format by extension). Our header checks run first; PCL's reader (not instrumented: a Debian
// library) only sees files that passed them, and a crash inside it is still a finding.
#include <cstddef>
#include <cstdint>

#include "drivers/pointcloud_io.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static semmap::fuzz::InputFile file("ply", ".ply");
  try {
    const semmap::PointMatrix points = semmap::loadPointCloud(file.write({data, size}));
    // Accepted clouds are finite with intensities scaled into [0, 1].
    FUZZ_CHECK(points.cols() == 4 && points.allFinite());
    FUZZ_CHECK(points.rows() == 0 || (points.col(3).minCoeff() >= 0.0f && points.col(3).maxCoeff() <= 1.0f));
  } catch (const semmap::Error&) {
  }
  return 0;
}

// Fuzz target: KITTI OXTS records and timestamps (drivers/oxts.hpp). The same bytes are read
// as an `oxts/data/NNNNNNNNNN.txt` record file (readOxtsFile → parseOxtsRecord), turned into a
// lidar pose as the raw-data driver does, and read as a `timestamps.txt`
// (readKittiTimestamps → parseKittiTimestamp per line).
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>

#include "drivers/oxts.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static semmap::fuzz::InputFile file("oxts", ".txt");
  const auto& path = file.write({data, size});
  try {
    const semmap::OxtsRecord record = semmap::readOxtsFile(path);
    FUZZ_CHECK(record.position().isValid());
    const semmap::EnuFrame frame(record.position());
    (void)semmap::poseFromOxts(record, frame, Eigen::Isometry3d::Identity());
  } catch (const semmap::Error&) {
  }
  try {
    (void)semmap::readKittiTimestamps(path);
  } catch (const semmap::Error&) {
  }
  return 0;
}

// Fuzz target: KITTI calibration text files (drivers/kitti_calib.hpp): calib_cam_to_cam.txt,
// calib_velo_to_cam.txt, calib_imu_to_velo.txt of the raw data, calib.txt of odometry and
// calib/NNNNNN.txt of object, read from a temp file and then asked for every key the drivers
// ask for, through the same accessors.
#include <cstddef>
#include <cstdint>

#include "drivers/kitti_calib.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

using semmap::KittiCalibFile;

/// Runs one accessor; a refused value is the reader doing its job.
template <typename F>
void ask(F&& accessor) {
  try {
    accessor();
  } catch (const semmap::Error&) {
  }
}

void askEverything(const KittiCalibFile& calib) {
  // 3×4 projections and [R|t] transforms (object, odometry, raw rectified projections).
  for (const char* key : {"P0", "P1", "P2", "P3", "P_rect_02", "Tr", "Tr_velo_to_cam", "Tr_imu_to_velo"}) {
    ask([&] { (void)semmap::splitProjection(calib.matrix3x4(key), calib.sourceName() + " [" + key + "]"); });
    ask([&] { (void)calib.rigid3x4(key); });
  }
  for (const char* key : {"R0_rect", "R_rect_00", "R_rect_02", "K_02"}) ask([&] { (void)calib.matrix3x3(key); });
  ask([&] { (void)calib.rigidRT("R", "T"); });
  ask([&] { (void)calib.vector3("T"); });
  ask([&] { (void)calib.values("S_rect_02", 2); });
  ask([&] { (void)calib.values("D_02", 5); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static semmap::fuzz::InputFile file("kitti_calib", ".txt");
  try {
    const KittiCalibFile calib = KittiCalibFile::read(file.write({data, size}));
    askEverything(calib);
  } catch (const semmap::Error&) {
  }
  return 0;
}

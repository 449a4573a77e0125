// Fuzz target: SemanticKITTI label files, `*.label` (drivers/kitti_scan.hpp
// readSemanticKittiLabels). The reader takes a path, so the input goes through a temp file.
#include <cstddef>
#include <cstdint>

#include "drivers/kitti_scan.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static semmap::fuzz::InputFile file("semantic_kitti_label", ".label");
  const auto& path = file.write({data, size});
  // The scan the labels belong to: one with as many points as the file holds whole labels
  // (accepted when the size is a multiple of 4), and one with a point more (always refused).
  for (const std::size_t expected_points : {size / 4, size / 4 + 1}) {
    try {
      const auto labels = semmap::readSemanticKittiLabels(path, expected_points);
      FUZZ_CHECK(labels.size() == expected_points && labels.size() * 4 == size);
    } catch (const semmap::Error&) {
    }
  }
  return 0;
}

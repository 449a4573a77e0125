// Fuzz target: semmap logs (drivers/log_format.hpp openSemmapLog, then every frame and pose).
//
// Every record carries a CRC-32 of its payload, so nearly every mutation of a payload would
// stop at the CRC check. Each input is therefore read twice: as it is (the checks on headers,
// sizes and CRCs), and with every record's CRC recomputed (docs/log-format.md layout), so that
// mutated payloads reach the decoders behind the CRC.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "drivers/log_format.hpp"
#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

constexpr std::size_t kFileHeaderBytes = 24;    // magic, version, header size, flags, reserved
constexpr std::size_t kRecordHeaderBytes = 16;  // tag, u64 payload size, u32 CRC

/// Rewrites the CRC of every record whose payload lies inside the file; stops at the first
/// record that does not fit. Returns whether anything changed.
bool repairCrcs(std::vector<std::uint8_t>& log) {
  if (log.size() < kFileHeaderBytes) return false;
  std::uint32_t header_size = 0;
  std::memcpy(&header_size, log.data() + 12, 4);
  bool changed = false;
  for (std::uint64_t at = header_size; at + kRecordHeaderBytes <= log.size();) {
    std::uint64_t size = 0;
    std::memcpy(&size, log.data() + at + 4, 8);
    const std::uint64_t payload = at + kRecordHeaderBytes;
    if (size > log.size() - payload) break;
    const std::uint32_t crc = semmap::crc32({log.data() + payload, static_cast<std::size_t>(size)});
    if (std::memcmp(log.data() + at + 12, &crc, 4) != 0) {
      std::memcpy(log.data() + at + 12, &crc, 4);
      changed = true;
    }
    at = payload + size;
  }
  return changed;
}

void readLog(const std::filesystem::path& path) {
  std::unique_ptr<semmap::FrameSource> log;
  try {
    log = semmap::openSemmapLog(path);
  } catch (const semmap::Error&) {
    return;
  }
  FUZZ_CHECK(log->info().format == "semmap-log");
  for (std::size_t i = 0; i < log->size(); ++i) {
    try {
      const semmap::Frame f = log->frame(i);
      // What the log writer guarantees, the reader must not accept otherwise.
      FUZZ_CHECK(f.points_lidar.allFinite());
      FUZZ_CHECK(f.point_labels.empty() || f.point_labels.size() == static_cast<std::size_t>(f.points_lidar.rows()));
      FUZZ_CHECK(!f.hasImage() || f.image_bgr.type() == CV_8UC3);
      FUZZ_CHECK(f.pixel_labels.empty() || f.pixel_labels.type() == CV_8UC1);
    } catch (const semmap::Error&) {
    }
    try {
      (void)log->pose(i);
    } catch (const semmap::Error&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static semmap::fuzz::InputFile file("semmap_log", ".semlog");
  readLog(file.write({data, size}));
  std::vector<std::uint8_t> repaired(data, data + size);
  if (repairCrcs(repaired)) readLog(file.write(repaired));
  return 0;
}

#pragma once
// semmap logs: the project's own recording format (docs/log-format.md). One file holds the
// recorded source's description and its frames — image (PNG), points, camera, extrinsic, pose,
// point and pixel labels — in records with a tag, a size and a CRC-32, so that truncation and
// corruption are detected and replay is bit-exact (every field of every frame equal).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <span>
#include <string>

#include "pipeline/crc32.hpp"
#include "drivers/source.hpp"

namespace semmap {

/// True when the file at `path` starts with the semmap log magic.
bool isSemmapLog(const std::filesystem::path& path);

/// How a log stores images and pixel labels. kPng: lossless PNG (level 1), about half the
/// size of a camera image; kRaw: the pixels as they are (version 2 logs), twice the size but
/// nothing to decode on replay — a live sensor's frames arrive decoded, and PNG decoding was
/// the feeder's whole cost when semmapd replays a log at 10 Hz (docs/log-format.md).
enum class LogImageCodec { kPng, kRaw };

/// Writes a log. The file appears under `path` only when close() succeeds (it is written to
/// `path.partial` and renamed), so a crash or an exception never leaves a half-written log that
/// looks complete. Not thread-safe (one writer).
class LogWriter {
 public:
  /// Starts a log describing `recorded` (its SourceInfo, kept in the log's INFO record).
  /// Throws kIo when the file cannot be created.
  LogWriter(const std::filesystem::path& path, const SourceInfo& recorded, LogImageCodec codec = LogImageCodec::kPng);
  ~LogWriter();  // removes the partial file unless close() succeeded
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  /// Appends a frame. kInvalidArgument naming the field when the frame cannot be replayed
  /// exactly: image not 8-bit BGR, pixel_labels not CV_8UC1 or not the image's size,
  /// point_labels count differing from the points, a non-finite point; kIo on write failure.
  void append(const Frame& frame);
  /// Writes the end record and moves the file into place. kIo on failure.
  void close();
  std::size_t framesWritten() const { return frames_; }

 private:
  std::filesystem::path path_, partial_;
  std::ofstream out_;
  std::size_t frames_ = 0;
  bool closed_ = false;
  LogImageCodec codec_ = LogImageCodec::kPng;
  void writeRecord(const char tag[4], const std::vector<std::uint8_t>& payload);
};

/// Opens a log (format "semmap-log"). Reads the record headers (not the payloads) to index the
/// frames: kCorrupt for a bad magic, an unknown version, a record running past the end of the
/// file (truncated), a missing end record or a frame count that disagrees with it. Each frame's
/// CRC and contents are checked when frame(i) reads it (kCorrupt naming the log and record).
std::unique_ptr<FrameSource> openSemmapLog(const std::filesystem::path& path);

}  // namespace semmap

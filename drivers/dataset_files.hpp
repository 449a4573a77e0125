#pragma once
// Checked file access shared by the dataset drivers: listing numbered frame files, reading whole
// files, text lines, numbers and images. Every failure is a semmap::Error naming the file.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

namespace semmap {

/// Non-throwing existence checks (false on any filesystem error).
bool isDirectory(const std::filesystem::path& path);
bool isRegularFile(const std::filesystem::path& path);

/// The FrameSource::frame() precondition as an error: kNotFound naming the source when i >= size.
void requireFrameIndex(std::size_t i, std::size_t size, const std::string& source_path);

/// One file of a per-frame folder ("velodyne/000012.bin" → stem "000012").
struct FrameFile {
  std::string stem;
  std::filesystem::path path;
};

/// Regular files in `dir` whose name ends with `extension` (e.g. ".png"), ordered by stem:
/// numerically when both stems are all digits, lexicographically otherwise. Throws kNotFound
/// when `dir` is not a directory. An empty result is not an error.
std::vector<FrameFile> listFrameFiles(const std::filesystem::path& dir, std::string_view extension);

/// The frame number of an all-digit stem ("0000000070" → 70); empty for other stems or overflow.
std::optional<std::size_t> parseFrameNumber(const std::string& stem);
/// KITTI raw's 10-digit zero-padded file name of a frame number (70, ".txt" → "0000000070.txt").
std::string frameFileName(std::size_t number, std::string_view extension);

/// Natural order of frame stems used by listFrameFiles.
bool stemLess(const std::string& a, const std::string& b);

/// Checks that two per-frame folders hold the same stems; kCorrupt naming the folders, their
/// counts and the first stem present in one but not the other ("mismatched frame counts").
void requireSameStems(const std::vector<FrameFile>& a, const std::filesystem::path& dir_a,
                      const std::vector<FrameFile>& b, const std::filesystem::path& dir_b);

/// For each file of `keys`, the same-stem file of `others`, or an empty path when it has none
/// (sparse ground truth: SemanticKITTI labels for some scans only). kCorrupt naming the first file
/// of `others` whose stem is not among `keys` (a label without its scan).
std::vector<std::filesystem::path> matchByStem(const std::vector<FrameFile>& keys, const std::filesystem::path& keys_dir,
                                               const std::vector<FrameFile>& others);

/// Where a calibration file is: `calib_dir/name` when calib_dir is given and holds it, else
/// `default_dir/name`. kNotFound naming every place looked in (and the --calib flag) otherwise.
std::filesystem::path findCalibrationFile(const std::string& name, const std::optional<std::string>& calib_dir,
                                          const std::filesystem::path& default_dir);

/// The whole file as bytes (kNotFound / kIo).
std::vector<std::uint8_t> readFileBytes(const std::filesystem::path& path);

/// The file's lines without trailing '\r' / '\n' (kNotFound / kIo).
std::vector<std::string> readTextLines(const std::filesystem::path& path);

/// Whitespace-separated numbers of `text`. Throws kCorrupt naming `where` when a token is not a
/// number or not finite.
std::vector<double> parseNumbers(std::string_view text, const std::string& where);

/// Decodes an 8-bit colour image to BGR (kNotFound / kCorrupt "unreadable image").
cv::Mat readImageBgr(const std::filesystem::path& path);

/// Decodes a single-channel 8-bit image exactly as stored (label-id PNGs); kCorrupt when the file
/// is unreadable or not 8-bit single-channel.
cv::Mat readImageGray8(const std::filesystem::path& path);

/// Width and height of an image without keeping it (decodes it; kCorrupt when unreadable).
cv::Size imageSize(const std::filesystem::path& path);

}  // namespace semmap

#include "drivers/dataset_files.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <span>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <system_error>

#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

bool allDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

void requireRegularFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(ErrorKind::kNotFound, path.string(), "file not found");
}

constexpr std::uint8_t kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

std::uint32_t bigEndian32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

/// Walks a PNG's chunks (length, type, data, CRC) up to IEND. libpng reports a truncated or
/// corrupted file by printing to stderr before OpenCV returns an empty image; checking the
/// structure first keeps library code silent and names the actual problem.
void checkPngChunks(const std::vector<std::uint8_t>& bytes, const fs::path& path) {
  std::size_t pos = sizeof kPngSignature;
  while (true) {
    if (pos + 12 > bytes.size())
      throw Error(ErrorKind::kCorrupt, path.string(), "unreadable image: PNG truncated (no IEND chunk)");
    const std::uint32_t length = bigEndian32(&bytes[pos]);
    if (length > bytes.size() - pos - 12)
      throw Error(ErrorKind::kCorrupt, path.string(), "unreadable image: PNG chunk runs past the end of the file (truncated)");
    const std::span<const std::uint8_t> typed(&bytes[pos + 4], 4 + std::size_t{length});
    if (crc32(typed) != bigEndian32(&bytes[pos + 8 + length]))
      throw Error(ErrorKind::kCorrupt, path.string(), "unreadable image: PNG chunk CRC mismatch (corrupted)");
    if (std::memcmp(&bytes[pos + 4], "IEND", 4) == 0) return;
    pos += 12 + std::size_t{length};
  }
}

/// Decodes with OpenCV; an empty result means the bytes are not an image OpenCV understands.
cv::Mat decode(const fs::path& path, int flags) {
  const std::vector<std::uint8_t> bytes = readFileBytes(path);
  if (bytes.empty()) throw Error(ErrorKind::kCorrupt, path.string(), "unreadable image: file is empty");
  if (bytes.size() >= sizeof kPngSignature && std::memcmp(bytes.data(), kPngSignature, sizeof kPngSignature) == 0)
    checkPngChunks(bytes, path);
  cv::Mat image;
  try {
    image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<std::uint8_t*>(bytes.data())),
                         flags);
  } catch (const cv::Exception& e) {
    throw Error(ErrorKind::kCorrupt, path.string(), std::string("unreadable image: ") + e.what());
  }
  if (image.empty()) throw Error(ErrorKind::kCorrupt, path.string(), "unreadable image (not a decodable PNG/JPEG)");
  return image;
}

}  // namespace

std::optional<std::size_t> parseFrameNumber(const std::string& stem) {
  if (!allDigits(stem) || stem.size() > 18) return std::nullopt;
  std::size_t value = 0;
  for (const char c : stem) value = value * 10 + static_cast<std::size_t>(c - '0');
  return value;
}

std::string frameFileName(std::size_t number, std::string_view extension) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%010zu", number);
  return std::string(buffer) + std::string(extension);
}

bool isDirectory(const fs::path& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

bool isRegularFile(const fs::path& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

void requireFrameIndex(std::size_t i, std::size_t size, const std::string& source_path) {
  if (i >= size)
    throw Error(ErrorKind::kNotFound, source_path,
                "frame " + std::to_string(i) + " out of range (" + std::to_string(size) + " frames)");
}

bool stemLess(const std::string& a, const std::string& b) {
  if (allDigits(a) && allDigits(b)) {
    // Compare as numbers without overflow: strip leading zeros, then length, then digits.
    const auto strip = [](const std::string& s) {
      const auto nz = s.find_first_not_of('0');
      return nz == std::string::npos ? std::string_view{} : std::string_view(s).substr(nz);
    };
    const std::string_view x = strip(a), y = strip(b);
    if (x.size() != y.size()) return x.size() < y.size();
    if (x != y) return x < y;
  }
  return a < b;
}

std::vector<FrameFile> listFrameFiles(const fs::path& dir, std::string_view extension) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(ErrorKind::kNotFound, dir.string(), "directory not found");
  std::vector<FrameFile> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file(ec)) continue;
    const std::string name = entry.path().filename().string();
    if (name.size() <= extension.size() || !name.ends_with(extension)) continue;
    files.push_back({name.substr(0, name.size() - extension.size()), entry.path()});
  }
  if (ec) throw Error(ErrorKind::kIo, dir.string(), "cannot list directory: " + ec.message());
  std::sort(files.begin(), files.end(), [](const FrameFile& a, const FrameFile& b) { return stemLess(a.stem, b.stem); });
  return files;
}

void requireSameStems(const std::vector<FrameFile>& a, const fs::path& dir_a, const std::vector<FrameFile>& b,
                      const fs::path& dir_b) {
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i].stem == b[i].stem) ++i;
  if (i == a.size() && i == b.size()) return;
  std::string detail;
  if (i < a.size() && (i >= b.size() || stemLess(a[i].stem, b[i].stem)))
    detail = "frame '" + a[i].stem + "' of " + dir_a.string() + " has no file in " + dir_b.string();
  else
    detail = "frame '" + b[i].stem + "' of " + dir_b.string() + " has no file in " + dir_a.string();
  throw Error(ErrorKind::kCorrupt, dir_a.string(),
              "mismatched frames: " + std::to_string(a.size()) + " files here, " + std::to_string(b.size()) + " in " +
                  dir_b.string() + "; " + detail);
}

std::vector<fs::path> matchByStem(const std::vector<FrameFile>& keys, const fs::path& keys_dir,
                                  const std::vector<FrameFile>& others) {
  std::vector<fs::path> matched(keys.size());
  std::size_t k = 0;
  for (const FrameFile& other : others) {
    while (k < keys.size() && stemLess(keys[k].stem, other.stem)) ++k;
    if (k == keys.size() || keys[k].stem != other.stem)
      throw Error(ErrorKind::kCorrupt, other.path.string(), "has no matching file '" + other.stem + ".*' in " + keys_dir.string());
    matched[k] = other.path;
  }
  return matched;
}

fs::path findCalibrationFile(const std::string& name, const std::optional<std::string>& calib_dir,
                             const fs::path& default_dir) {
  std::error_code ec;
  if (calib_dir && fs::is_regular_file(fs::path(*calib_dir) / name, ec)) return fs::path(*calib_dir) / name;
  if (fs::is_regular_file(default_dir / name, ec)) return default_dir / name;
  std::string looked = (default_dir / name).string();
  if (calib_dir) looked = (fs::path(*calib_dir) / name).string() + " or " + looked;
  throw Error(ErrorKind::kNotFound, looked, "calibration file not found (pass --calib DIR holding " + name + ")");
}

std::vector<std::uint8_t> readFileBytes(const fs::path& path) {
  requireRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kIo, path.string(), "cannot open file for reading");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw Error(ErrorKind::kIo, path.string(), "cannot determine file size");
  in.seekg(0, std::ios::beg);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw Error(ErrorKind::kIo, path.string(), "read failed");
  return bytes;
}

std::vector<std::string> readTextLines(const fs::path& path) {
  requireRegularFile(path);
  std::ifstream in(path);
  if (!in) throw Error(ErrorKind::kIo, path.string(), "cannot open file for reading");
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.pop_back();
    lines.push_back(std::move(line));
  }
  if (in.bad()) throw Error(ErrorKind::kIo, path.string(), "read failed");
  return lines;
}

std::vector<double> parseNumbers(std::string_view text, const std::string& where) {
  std::vector<double> values;
  std::size_t i = 0;
  const auto isSpace = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (i < text.size()) {
    while (i < text.size() && isSpace(text[i])) ++i;
    if (i >= text.size()) break;
    std::size_t j = i;
    while (j < text.size() && !isSpace(text[j])) ++j;
    const std::string_view token = text.substr(i, j - i);
    // from_chars rejects a leading '+', which some writers emit; accept it explicitly.
    const std::string_view digits = token.front() == '+' ? token.substr(1) : token;
    double value = 0.0;
    const auto [end, err] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (err != std::errc() || end != digits.data() + digits.size())
      throw Error(ErrorKind::kCorrupt, where, "'" + std::string(token) + "' is not a number");
    if (!std::isfinite(value)) throw Error(ErrorKind::kCorrupt, where, "non-finite value '" + std::string(token) + "'");
    values.push_back(value);
    i = j;
  }
  return values;
}

cv::Mat readImageBgr(const fs::path& path) { return decode(path, cv::IMREAD_COLOR); }

cv::Mat readImageGray8(const fs::path& path) {
  cv::Mat image = decode(path, cv::IMREAD_UNCHANGED);
  if (image.type() != CV_8UC1)
    throw Error(ErrorKind::kCorrupt, path.string(),
                "label image must be 8-bit single-channel, got " + std::to_string(image.channels()) + " channel(s) of depth " +
                    std::to_string(image.depth()));
  return image;
}

cv::Size imageSize(const fs::path& path) { return decode(path, cv::IMREAD_COLOR).size(); }

}  // namespace semmap

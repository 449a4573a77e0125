#include "drivers/kitti_scan.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>

#include "drivers/dataset_files.hpp"
#include "pipeline/error.hpp"

namespace semmap {

// Both formats are little-endian on disk and read with memcpy.
static_assert(std::endian::native == std::endian::little, "semmap's binary readers assume a little-endian host");

namespace {
constexpr std::size_t kBytesPerPoint = 4 * sizeof(float);
}

PointMatrix decodeVelodyneScan(std::span<const std::uint8_t> bytes, const std::string& where) {
  if (bytes.empty()) throw Error(ErrorKind::kCorrupt, where, "scan file is empty");
  if (bytes.size() % kBytesPerPoint != 0)
    throw Error(ErrorKind::kCorrupt, where,
                "size " + std::to_string(bytes.size()) + " bytes is not a multiple of 16 (4 float32 per point): "
                "truncated or not a Velodyne scan");
  const std::size_t n = bytes.size() / kBytesPerPoint;
  PointMatrix points(static_cast<Eigen::Index>(n), 4);
  std::memcpy(points.data(), bytes.data(), bytes.size());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite())
      throw Error(ErrorKind::kCorrupt, where, "point " + std::to_string(i) + " has a NaN or infinite value");
  }
  return points;
}

PointMatrix readVelodyneScan(const std::filesystem::path& path) {
  const std::vector<std::uint8_t> bytes = readFileBytes(path);
  return decodeVelodyneScan(bytes, path.string());
}

std::vector<std::uint32_t> readSemanticKittiLabels(const std::filesystem::path& path, std::size_t expected_points) {
  const std::vector<std::uint8_t> bytes = readFileBytes(path);
  if (bytes.size() % sizeof(std::uint32_t) != 0)
    throw Error(ErrorKind::kCorrupt, path.string(),
                "size " + std::to_string(bytes.size()) + " bytes is not a multiple of 4 (uint32 per point)");
  const std::size_t n = bytes.size() / sizeof(std::uint32_t);
  if (n != expected_points)
    throw Error(ErrorKind::kCorrupt, path.string(),
                "holds " + std::to_string(n) + " labels but its scan has " + std::to_string(expected_points) + " points");
  std::vector<std::uint32_t> labels(n);
  if (n > 0) std::memcpy(labels.data(), bytes.data(), bytes.size());
  return labels;
}

void writeVelodyneScan(const std::filesystem::path& path, const PointMatrix& points) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(ErrorKind::kIo, path.string(), "cannot open for writing");
  out.write(reinterpret_cast<const char*>(points.data()),
            static_cast<std::streamsize>(points.size() * static_cast<Eigen::Index>(sizeof(float))));
  if (!out) throw Error(ErrorKind::kIo, path.string(), "write failed");
}

}  // namespace semmap

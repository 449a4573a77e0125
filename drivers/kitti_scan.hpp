#pragma once
// KITTI Velodyne scans (`*.bin`: N × 4 little-endian float32 x, y, z [m], reflectance) and
// SemanticKITTI label files (`*.label`: N little-endian uint32, semantic id in the low 16 bits).
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "pipeline/frame.hpp"

namespace semmap {

/// Reads a scan. Throws semmap::Error naming the file: kNotFound, kIo, kCorrupt when the size is
/// not a multiple of 16 bytes, the file is empty, or a coordinate / reflectance is NaN or infinite
/// (naming the first bad point).
PointMatrix readVelodyneScan(const std::filesystem::path& path);

/// Decodes the bytes of a scan (for callers that already hold them); `where` names the source.
PointMatrix decodeVelodyneScan(std::span<const std::uint8_t> bytes, const std::string& where);

/// Reads a label file holding exactly `expected_points` labels (kCorrupt when the size is not a
/// multiple of 4 or the count differs from its scan's). Returns the raw 32-bit values
/// (instance id << 16 | semantic id).
std::vector<std::uint32_t> readSemanticKittiLabels(const std::filesystem::path& path, std::size_t expected_points);

/// Writes a scan in the same format (used by tests and tools); throws kIo on failure.
void writeVelodyneScan(const std::filesystem::path& path, const PointMatrix& points);

}  // namespace semmap

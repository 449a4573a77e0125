#pragma once
// PCD and PLY point-cloud files (through PCL's io; this pair of files is the only place PCL is
// included). Clouds come in as x, y, z [m] and intensity: fields `intensity`, `reflectance` or `i`
// (any numeric type) — scaled into [0, 1] when stored as 8-bit (0–255) or 16-bit (0–65535)
// values, 0 when the cloud has none.
#include <filesystem>

#include "pipeline/frame.hpp"

namespace semmap {

/// Loads `*.pcd` or `*.ply` (by extension, case-insensitive). Throws semmap::Error naming the
/// file: kNotFound, kUnsupported (other extensions), kCorrupt (PCL cannot parse it — truncated,
/// garbage —, no x/y/z fields, a NaN / infinite coordinate, intensity beyond 65535 or negative).
PointMatrix loadPointCloud(const std::filesystem::path& path);

/// Writes x, y, z, intensity as a binary PCD or binary little-endian PLY (by extension), float32
/// fields. kIo / kUnsupported on failure.
void savePointCloud(const std::filesystem::path& path, const PointMatrix& points);

}  // namespace semmap

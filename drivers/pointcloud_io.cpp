#include "drivers/pointcloud_io.hpp"

// PCL is heavy and warns through its own console; keep it to this file (docs/DESIGN.md).
#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>
#include <system_error>

#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

enum class CloudFormat { kPcd, kPly };

CloudFormat formatOf(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".pcd") return CloudFormat::kPcd;
  if (ext == ".ply") return CloudFormat::kPly;
  throw Error(ErrorKind::kUnsupported, path.string(), "point cloud must be .pcd or .ply");
}

/// Library code does not print: PCL's console messages are turned off once, for the process.
void silencePcl() {
  static std::once_flag once;
  std::call_once(once, [] { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); });
}

const pcl::PCLPointField* findField(const pcl::PCLPointCloud2& cloud, std::initializer_list<const char*> names) {
  for (const char* name : names)
    for (const auto& f : cloud.fields)
      if (f.name == name) return &f;
  return nullptr;
}

std::size_t fieldSize(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8: case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16: case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32: case pcl::PCLPointField::UINT32: case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

double readValue(const std::uint8_t* p, std::uint8_t datatype) {
  const auto as = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (datatype) {
    case pcl::PCLPointField::INT8: return as(std::int8_t{});
    case pcl::PCLPointField::UINT8: return as(std::uint8_t{});
    case pcl::PCLPointField::INT16: return as(std::int16_t{});
    case pcl::PCLPointField::UINT16: return as(std::uint16_t{});
    case pcl::PCLPointField::INT32: return as(std::int32_t{});
    case pcl::PCLPointField::UINT32: return as(std::uint32_t{});
    case pcl::PCLPointField::FLOAT32: return as(float{});
    default: return as(double{});
  }
}

/// Checks a field's type and that it fits in the point step.
void checkField(const pcl::PCLPointCloud2& cloud, const pcl::PCLPointField& field, const std::string& where) {
  const std::size_t size = fieldSize(field.datatype);
  if (size == 0) throw Error(ErrorKind::kCorrupt, where, "field '" + field.name + "' has an unknown data type");
  if (field.offset + size > cloud.point_step)
    throw Error(ErrorKind::kCorrupt, where, "field '" + field.name + "' lies beyond the point size");
}

PointMatrix toPointMatrix(const pcl::PCLPointCloud2& cloud, const std::string& where) {
  const pcl::PCLPointField* fx = findField(cloud, {"x"});
  const pcl::PCLPointField* fy = findField(cloud, {"y"});
  const pcl::PCLPointField* fz = findField(cloud, {"z"});
  if (!fx || !fy || !fz) throw Error(ErrorKind::kCorrupt, where, "point cloud has no x, y, z fields");
  const pcl::PCLPointField* fi = findField(cloud, {"intensity", "reflectance", "i"});
  for (const auto* f : {fx, fy, fz, fi})
    if (f) checkField(cloud, *f, where);
  const std::size_t n = static_cast<std::size_t>(cloud.width) * cloud.height;
  if (cloud.data.size() < n * cloud.point_step)
    throw Error(ErrorKind::kCorrupt, where, "point data shorter than its header announces (truncated)");

  PointMatrix points(static_cast<Eigen::Index>(n), 4);
  double max_intensity = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = cloud.data.data() + i * cloud.point_step;
    const double x = readValue(p + fx->offset, fx->datatype), y = readValue(p + fy->offset, fy->datatype),
                 z = readValue(p + fz->offset, fz->datatype);
    const double intensity = fi ? readValue(p + fi->offset, fi->datatype) : 0.0;
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      throw Error(ErrorKind::kCorrupt, where, "point " + std::to_string(i) + " has a NaN or infinite coordinate");
    if (!std::isfinite(intensity) || intensity < 0.0)
      throw Error(ErrorKind::kCorrupt, where, "point " + std::to_string(i) + " has an invalid intensity");
    max_intensity = std::max(max_intensity, intensity);
    points.row(static_cast<Eigen::Index>(i)) << static_cast<float>(x), static_cast<float>(y), static_cast<float>(z),
        static_cast<float>(intensity);
  }
  // Intensity conventions: [0, 1] kept; 8- or 16-bit integer ranges scaled into [0, 1].
  if (max_intensity > 65535.0) throw Error(ErrorKind::kCorrupt, where, "intensity beyond 65535: unknown scale");
  if (max_intensity > 1.0) points.col(3) /= max_intensity > 255.0 ? 65535.0f : 255.0f;
  return points;
}

}  // namespace

PointMatrix loadPointCloud(const fs::path& path) {
  const CloudFormat format = formatOf(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(ErrorKind::kNotFound, path.string(), "file not found");
  if (fs::file_size(path, ec) == 0) throw Error(ErrorKind::kCorrupt, path.string(), "point cloud file is empty");
  silencePcl();
  pcl::PCLPointCloud2 cloud;
  int status = -1;
  try {
    status = format == CloudFormat::kPcd ? pcl::io::loadPCDFile(path.string(), cloud) : pcl::io::loadPLYFile(path.string(), cloud);
  } catch (const std::exception& e) {
    throw Error(ErrorKind::kCorrupt, path.string(), std::string("cannot parse point cloud: ") + e.what());
  }
  if (status < 0)
    throw Error(ErrorKind::kCorrupt, path.string(),
                std::string("cannot parse point cloud (not a valid ") + (format == CloudFormat::kPcd ? "PCD" : "PLY") +
                    " file, or truncated)");
  return toPointMatrix(cloud, path.string());
}

void savePointCloud(const fs::path& path, const PointMatrix& points) {
  const CloudFormat format = formatOf(path);
  silencePcl();
  pcl::PointCloud<pcl::PointXYZI> cloud;
  cloud.resize(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    auto& p = cloud[static_cast<std::size_t>(i)];
    p.x = points(i, 0);
    p.y = points(i, 1);
    p.z = points(i, 2);
    p.intensity = points(i, 3);
  }
  const int status = format == CloudFormat::kPcd ? pcl::io::savePCDFileBinary(path.string(), cloud)
                                                 : pcl::io::savePLYFileBinary(path.string(), cloud);
  if (status < 0) throw Error(ErrorKind::kIo, path.string(), "cannot write point cloud");
}

}  // namespace semmap

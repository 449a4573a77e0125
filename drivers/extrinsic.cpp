#include "drivers/extrinsic.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <istream>
#include <map>
#include <ostream>
#include <sstream>

#include "drivers/dataset_files.hpp"
#include "drivers/kitti_calib.hpp"
#include "pipeline/error.hpp"

namespace semmap {

namespace {

constexpr const char* kMagic = "semmap_calibration";
constexpr int kVersion = 1;

struct KeyLine {
  std::vector<double> values;
  std::string where;  // "file:line"
};

std::string stripComment(const std::string& line) {
  const auto hash = line.find('#');
  return hash == std::string::npos ? line : line.substr(0, hash);
}

std::vector<double> take(const std::map<std::string, KeyLine>& keys, const std::string& key, std::size_t count) {
  const KeyLine& k = keys.at(key);
  if (k.values.size() != count)
    throw Error(ErrorKind::kCorrupt, k.where,
                "'" + key + "' needs " + std::to_string(count) + " values, got " + std::to_string(k.values.size()));
  return k.values;
}

void writeNumbers(std::ostream& out, const double* v, std::size_t n) {
  char buffer[40];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(buffer, sizeof buffer, "%.17g", v[i]);
    out << ' ' << buffer;
  }
}

}  // namespace

CalibrationFile parseCalibration(std::istream& in, const std::string& source_name) {
  static const char* const kKnown[] = {kMagic, "T_camera_lidar", "K", "distortion", "image_size"};
  std::map<std::string, KeyLine> keys;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::istringstream tokens(stripComment(line));
    std::string key;
    if (!(tokens >> key)) continue;
    const std::string where = source_name + ":" + std::to_string(number);
    if (keys.empty() && key != kMagic)
      throw Error(ErrorKind::kCorrupt, where, std::string("not a semmap calibration file (first key must be '") + kMagic + "')");
    if (std::find(std::begin(kKnown), std::end(kKnown), key) == std::end(kKnown))
      throw Error(ErrorKind::kCorrupt, where, "unknown key '" + key + "'");
    std::string rest;
    std::getline(tokens, rest);
    KeyLine parsed{parseNumbers(rest, where + " [" + key + "]"), where};
    if (!keys.emplace(key, std::move(parsed)).second) throw Error(ErrorKind::kCorrupt, where, "key '" + key + "' given twice");
  }
  if (in.bad()) throw Error(ErrorKind::kIo, source_name, "read failed");
  if (keys.empty()) throw Error(ErrorKind::kCorrupt, source_name, "empty calibration file");
  const auto version = take(keys, kMagic, 1);
  if (version[0] != kVersion)
    throw Error(ErrorKind::kUnsupported, keys.at(kMagic).where,
                "calibration file version " + std::to_string(version[0]) + " (this build reads version 1)");
  if (!keys.count("T_camera_lidar")) throw Error(ErrorKind::kCorrupt, source_name, "missing key 'T_camera_lidar'");

  CalibrationFile calibration;
  const auto t = take(keys, "T_camera_lidar", 12);
  Eigen::Matrix3d R;
  R << t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10];
  calibration.T_camera_lidar = rigidFromRt(R, Eigen::Vector3d(t[3], t[7], t[11]), keys.at("T_camera_lidar").where);

  const bool has_k = keys.count("K") > 0;
  if (!has_k) {
    for (const char* needs_k : {"distortion", "image_size"})
      if (keys.count(needs_k)) throw Error(ErrorKind::kCorrupt, keys.at(needs_k).where, std::string("'") + needs_k + "' given without 'K'");
    return calibration;
  }
  if (!keys.count("image_size")) throw Error(ErrorKind::kCorrupt, source_name, "'K' given without 'image_size'");
  CameraModel camera;
  const auto k = take(keys, "K", 9);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) camera.K(r, c) = k[static_cast<std::size_t>(3 * r + c)];
  if (keys.count("distortion")) {
    const auto d = take(keys, "distortion", 5);
    for (int i = 0; i < 5; ++i) camera.distortion(i) = d[static_cast<std::size_t>(i)];
  }
  const auto size = take(keys, "image_size", 2);
  if (size[0] != std::floor(size[0]) || size[1] != std::floor(size[1]) || size[0] < 1 || size[1] < 1 ||
      size[0] > 1e6 || size[1] > 1e6)
    throw Error(ErrorKind::kCorrupt, keys.at("image_size").where, "image_size must be two positive integers");
  camera.width = static_cast<int>(size[0]);
  camera.height = static_cast<int>(size[1]);
  std::string why;
  if (!camera.isValid(&why)) throw Error(ErrorKind::kCorrupt, keys.at("K").where, "invalid camera: " + why);
  calibration.camera = camera;
  return calibration;
}

CalibrationFile readCalibrationFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(ErrorKind::kNotFound, path, "calibration file not found");
  std::ifstream in(path);
  if (!in) throw Error(ErrorKind::kIo, path, "cannot open for reading");
  return parseCalibration(in, path);
}

void writeCalibration(std::ostream& out, const CalibrationFile& calibration) {
  out << "# semmap calibration file (docs/datasets.md): T_camera_lidar maps lidar points into the camera frame\n";
  out << kMagic << ' ' << kVersion << '\n';
  const Eigen::Matrix<double, 3, 4, Eigen::RowMajor> Rt = calibration.T_camera_lidar.matrix().topRows<3>();
  out << "T_camera_lidar";
  writeNumbers(out, Rt.data(), 12);
  out << '\n';
  if (calibration.camera) {
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> K = calibration.camera->K;
    out << "K";
    writeNumbers(out, K.data(), 9);
    out << "\ndistortion";
    writeNumbers(out, calibration.camera->distortion.data(), 5);
    out << "\nimage_size " << calibration.camera->width << ' ' << calibration.camera->height << '\n';
  }
}

void writeCalibrationFile(const std::string& path, const CalibrationFile& calibration) {
  const std::string temporary = path + ".tmp";
  {
    std::ofstream out(temporary, std::ios::trunc);
    if (!out) throw Error(ErrorKind::kIo, path, "cannot open for writing");
    writeCalibration(out, calibration);
    out.flush();
    if (!out) throw Error(ErrorKind::kIo, path, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(temporary, path, ec);
  if (ec) throw Error(ErrorKind::kIo, path, "cannot move temporary file into place: " + ec.message());
}

void applyCalibrationOverride(const std::optional<std::string>& file, CameraModel* camera,
                              Eigen::Isometry3d* T_camera_lidar) {
  if (file) applyCalibrationOverride(readCalibrationFile(*file), camera, T_camera_lidar);
}

void applyCalibrationOverride(const CalibrationFile& calibration, CameraModel* camera, Eigen::Isometry3d* T_camera_lidar) {
  *T_camera_lidar = calibration.T_camera_lidar;
  if (calibration.camera) *camera = *calibration.camera;
}

std::string describeCalibration(const CameraModel& camera, const Eigen::Isometry3d& T_camera_lidar) {
  char buffer[256];
  const double angle_deg = Eigen::AngleAxisd(T_camera_lidar.linear()).angle() * 180.0 / M_PI;
  std::snprintf(buffer, sizeof buffer, "fx=%.2f fy=%.2f cx=%.2f cy=%.2f %dx%d | T_camera_lidar |t|=%.3f m rot=%.1f deg",
                camera.K(0, 0), camera.K(1, 1), camera.K(0, 2), camera.K(1, 2), camera.width, camera.height,
                T_camera_lidar.translation().norm(), angle_deg);
  return buffer;
}

}  // namespace semmap

#include "drivers/kitti_calib.hpp"

#include <cmath>

#include "drivers/dataset_files.hpp"
#include "pipeline/error.hpp"

namespace semmap {

namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

constexpr double kRotationTolerance = 1e-4;

}  // namespace

KittiCalibFile KittiCalibFile::read(const std::filesystem::path& path) { return parse(readTextLines(path), path.string()); }

KittiCalibFile KittiCalibFile::parse(const std::vector<std::string>& lines, const std::string& source_name) {
  KittiCalibFile file;
  file.source_ = source_name;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string line = trim(lines[i]);
    if (line.empty()) continue;
    const std::string at = source_name + ":" + std::to_string(i + 1);
    const auto colon = line.find(':');
    if (colon == std::string::npos || colon == 0)
      throw Error(ErrorKind::kCorrupt, at, "expected 'key: values', got '" + line.substr(0, 40) + "'");
    const std::string key = trim(line.substr(0, colon));
    if (!file.raw_.emplace(key, line.substr(colon + 1)).second)
      throw Error(ErrorKind::kCorrupt, at, "key '" + key + "' appears twice");
  }
  if (file.raw_.empty()) throw Error(ErrorKind::kCorrupt, source_name, "calibration file is empty");
  return file;
}

std::vector<double> KittiCalibFile::values(const std::string& key, std::size_t count) const {
  const auto it = raw_.find(key);
  if (it == raw_.end()) throw Error(ErrorKind::kCorrupt, source_, "missing calibration key '" + key + "'");
  std::vector<double> v = parseNumbers(it->second, where(key));
  if (v.size() != count)
    throw Error(ErrorKind::kCorrupt, where(key),
                "expected " + std::to_string(count) + " values, got " + std::to_string(v.size()));
  return v;
}

Eigen::Matrix3d KittiCalibFile::matrix3x3(const std::string& key) const {
  const auto v = values(key, 9);
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = v[static_cast<std::size_t>(3 * r + c)];
  return m;
}

Eigen::Matrix<double, 3, 4> KittiCalibFile::matrix3x4(const std::string& key) const {
  const auto v = values(key, 12);
  Eigen::Matrix<double, 3, 4> m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<std::size_t>(4 * r + c)];
  return m;
}

Eigen::Vector3d KittiCalibFile::vector3(const std::string& key) const {
  const auto v = values(key, 3);
  return {v[0], v[1], v[2]};
}

Eigen::Isometry3d KittiCalibFile::rigid3x4(const std::string& key) const {
  const Eigen::Matrix<double, 3, 4> m = matrix3x4(key);
  return rigidFromRt(m.leftCols<3>(), m.col(3), where(key));
}

Eigen::Isometry3d KittiCalibFile::rigidRT(const std::string& r_key, const std::string& t_key) const {
  return rigidFromRt(matrix3x3(r_key), vector3(t_key), where(r_key));
}

SplitProjection splitProjection(const Eigen::Matrix<double, 3, 4>& P, const std::string& where) {
  const Eigen::Matrix3d K = P.leftCols<3>();
  const bool upper = K(1, 0) == 0.0 && K(2, 0) == 0.0 && K(2, 1) == 0.0 && K(2, 2) == 1.0;
  if (!upper || !(K(0, 0) > 0.0) || !(K(1, 1) > 0.0))
    throw Error(ErrorKind::kCorrupt, where,
                "projection matrix is not K·[I|t] (expects upper-triangular K with positive focal lengths and "
                "last row 0 0 1)");
  SplitProjection split;
  split.K = K;
  // P's last column is K·t; K is upper triangular, so solve by back substitution.
  split.t = K.triangularView<Eigen::Upper>().solve(P.col(3));
  return split;
}

Eigen::Isometry3d rigidFromRt(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& where) {
  if (!R.allFinite() || !t.allFinite()) throw Error(ErrorKind::kCorrupt, where, "non-finite transform");
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality > kRotationTolerance || R.determinant() < 0.0)
    throw Error(ErrorKind::kCorrupt, where,
                "rotation is not orthonormal (max |RᵀR − I| = " + std::to_string(orthogonality) + ")");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

}  // namespace semmap

#include "drivers/oxts.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>

#include "drivers/dataset_files.hpp"
#include "pipeline/error.hpp"

namespace semmap {

OxtsRecord parseOxtsRecord(const std::string& text, const std::string& where) {
  const std::vector<double> v = parseNumbers(text, where);
  if (v.size() != OxtsRecord::kNumFields)
    throw Error(ErrorKind::kCorrupt, where,
                "OXTS record must hold " + std::to_string(OxtsRecord::kNumFields) + " numbers, got " +
                    std::to_string(v.size()));
  OxtsRecord record;
  std::copy(v.begin(), v.end(), record.fields.begin());
  if (!record.position().isValid())
    throw Error(ErrorKind::kCorrupt, where, "latitude / longitude out of range");
  return record;
}

OxtsRecord readOxtsFile(const std::filesystem::path& path) {
  const std::vector<std::string> lines = readTextLines(path);
  std::string text;
  for (const auto& line : lines) {
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    if (!text.empty()) throw Error(ErrorKind::kCorrupt, path.string(), "OXTS file holds more than one record");
    text = line;
  }
  if (text.empty()) throw Error(ErrorKind::kCorrupt, path.string(), "OXTS file is empty");
  return parseOxtsRecord(text, path.string());
}

Eigen::Matrix3d rotationFromRollPitchYaw(double roll_rad, double pitch_rad, double yaw_rad) {
  return (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d imuPose(const OxtsRecord& record, const EnuFrame& world) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationFromRollPitchYaw(record.roll_rad(), record.pitch_rad(), record.yaw_rad());
  T.translation() = world.toEnu(record.position());
  return T;
}

Pose poseFromOxts(const OxtsRecord& record, const EnuFrame& frame, const Eigen::Isometry3d& T_velo_imu) {
  Pose pose;
  pose.T_world_lidar = imuPose(record, frame) * T_velo_imu.inverse();
  const double variance = record.pos_accuracy_m() * record.pos_accuracy_m();
  for (int i = 0; i < 3; ++i) pose.covariance(i, i) = variance;
  pose.source = "oxts";
  pose.enu_origin = frame.origin();
  return pose;
}

std::vector<Pose> readOxtsPoses(const std::filesystem::path& oxts_dir, const std::vector<std::size_t>& frame_numbers,
                                const std::optional<GeoPoint>& origin, const Eigen::Isometry3d& T_velo_imu) {
  const std::vector<FrameFile> files = listFrameFiles(oxts_dir / "data", ".txt");
  if (files.empty()) throw Error(ErrorKind::kCorrupt, (oxts_dir / "data").string(), "no OXTS records");
  std::map<std::size_t, std::filesystem::path> by_number;
  for (const FrameFile& f : files) {
    const auto number = parseFrameNumber(f.stem);
    if (!number) throw Error(ErrorKind::kCorrupt, f.path.string(), "OXTS record name is not a frame number");
    by_number.emplace(*number, f.path);
  }
  const EnuFrame world(origin ? *origin : readOxtsFile(by_number.begin()->second).position());
  std::vector<Pose> poses;
  poses.reserve(frame_numbers.size());
  for (const std::size_t number : frame_numbers) {
    const auto it = by_number.find(number);
    if (it == by_number.end())
      throw Error(ErrorKind::kCorrupt, (oxts_dir / "data").string(),
                  "no OXTS record for frame " + std::to_string(number) + " (" + frameFileName(number, ".txt") + ")");
    poses.push_back(poseFromOxts(readOxtsFile(it->second), world, T_velo_imu));
  }
  return poses;
}

std::int64_t parseKittiTimestamp(const std::string& text, const std::string& where) {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0, second = 0, consumed = 0;
  if (std::sscanf(text.c_str(), "%4d-%2d-%2d %2d:%2d:%2d%n", &year, &month, &day, &hour, &minute, &second, &consumed) != 6)
    throw Error(ErrorKind::kCorrupt, where, "timestamp '" + text + "' is not 'YYYY-MM-DD HH:MM:SS.fffffffff'");
  if (month < 1 || month > 12 || day < 1 || day > 31 || hour > 23 || minute > 59 || second > 60)
    throw Error(ErrorKind::kCorrupt, where, "timestamp '" + text + "' has a field out of range");
  // Nanoseconds since 1970 in an int64 reach from 1677 to 2262: whole years inside that span.
  if (year < 1678 || year > 2261)
    throw Error(ErrorKind::kCorrupt, where, "timestamp '" + text + "' has a year outside 1678..2261");
  std::int64_t fraction_ns = 0;
  std::size_t i = static_cast<std::size_t>(consumed);
  if (i < text.size() && text[i] == '.') {
    std::int64_t scale = 100000000;
    for (++i; i < text.size() && text[i] >= '0' && text[i] <= '9'; ++i) {
      fraction_ns += (text[i] - '0') * scale;
      scale /= 10;
    }
  }
  while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
  if (i != text.size()) throw Error(ErrorKind::kCorrupt, where, "trailing characters in timestamp '" + text + "'");
  std::tm tm{};
  tm.tm_year = year - 1900;
  tm.tm_mon = month - 1;
  tm.tm_mday = day;
  tm.tm_hour = hour;
  tm.tm_min = minute;
  tm.tm_sec = second;
  const std::time_t seconds = timegm(&tm);
  return static_cast<std::int64_t>(seconds) * 1000000000LL + fraction_ns;
}

std::vector<std::int64_t> readKittiTimestamps(const std::filesystem::path& path) {
  std::vector<std::string> lines = readTextLines(path);
  while (!lines.empty() && lines.back().find_first_not_of(" \t") == std::string::npos) lines.pop_back();
  std::vector<std::int64_t> stamps;
  stamps.reserve(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i)
    stamps.push_back(parseKittiTimestamp(lines[i], path.string() + ":" + std::to_string(i + 1)));
  return stamps;
}

}  // namespace semmap

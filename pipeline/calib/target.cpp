#include "pipeline/calib/target.hpp"

#include <cmath>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include "pipeline/error.hpp"

namespace semmap::calib {
namespace {

const std::map<std::string, Bgr>& namedColours() {
  static const std::map<std::string, Bgr> kNames{
      {"red", {40, 40, 200}},     {"white", {235, 235, 235}}, {"blue", {170, 90, 30}},
      {"green", {60, 160, 40}},   {"yellow", {40, 210, 230}}, {"black", {20, 20, 20}},
  };
  return kNames;
}

double parseNumber(const std::string& value, const std::string& where, const std::string& key) {
  std::istringstream ss(value);
  double v = 0.0;
  std::string rest;
  if (!(ss >> v) || (ss >> rest) || !std::isfinite(v))
    throw Error(ErrorKind::kCorrupt, where, "key '" + key + "': '" + value + "' is not a finite number");
  return v;
}

Bgr parseColour(const std::string& value, const std::string& where, const std::string& key) {
  if (auto it = namedColours().find(value); it != namedColours().end()) return it->second;
  std::vector<int> channels;
  std::stringstream ss(value);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::istringstream is(item);
    int c = -1;
    std::string rest;
    if (!(is >> c) || (is >> rest) || c < 0 || c > 255) channels.push_back(-1);
    else channels.push_back(c);
  }
  if (channels.size() != 3 || channels[0] < 0 || channels[1] < 0 || channels[2] < 0)
    throw Error(ErrorKind::kCorrupt, where,
                "key '" + key + "': '" + value + "' is neither a colour name nor B,G,R with values 0..255");
  return {channels[0], channels[1], channels[2]};
}

std::string formatColour(const Bgr& c) {
  return std::to_string(c.b) + "," + std::to_string(c.g) + "," + std::to_string(c.r);
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

}  // namespace

bool TargetSpec::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  const std::pair<const char*, double> positive[] = {
      {"background_width_m", background_width_m}, {"background_height_m", background_height_m},
      {"foreground_width_m", foreground_width_m}, {"foreground_height_m", foreground_height_m},
      {"standoff_m", standoff_m}};
  for (const auto& [key, v] : positive)
    if (!(std::isfinite(v) && v > 0.0)) return fail(std::string(key) + " must be finite and > 0");
  if (!std::isfinite(foreground_offset_x_m) || !std::isfinite(foreground_offset_y_m))
    return fail("foreground_offset_x_m / foreground_offset_y_m must be finite");
  // A visible band of background all round the foreground is what lets both outlines be seen.
  const double margin_x = 0.5 * (background_width_m - foreground_width_m) - std::abs(foreground_offset_x_m);
  const double margin_y = 0.5 * (background_height_m - foreground_height_m) - std::abs(foreground_offset_y_m);
  const double min_margin = 0.05 * std::min(background_width_m, background_height_m);
  if (margin_x < min_margin)
    return fail("foreground_width_m / foreground_offset_x_m: the foreground must lie inside the background "
                "with a visible margin on both sides");
  if (margin_y < min_margin)
    return fail("foreground_height_m / foreground_offset_y_m: the foreground must lie inside the background "
                "with a visible margin above and below");
  if (std::abs(background_width_m - background_height_m) < 0.02 * background_width_m)
    return fail("background_width_m / background_height_m: a square target's corners cannot be told apart; "
                "make width and height differ");
  if (std::abs(foreground_width_m - foreground_height_m) < 0.02 * foreground_width_m)
    return fail("foreground_width_m / foreground_height_m: a square foreground's corners cannot be told apart; "
                "make width and height differ");
  return true;
}

TargetSpec parseTargetSpec(std::istream& in, const std::string& where) {
  TargetSpec spec;
  std::map<std::string, double*> numbers{
      {"background_width_m", &spec.background_width_m},   {"background_height_m", &spec.background_height_m},
      {"foreground_width_m", &spec.foreground_width_m},   {"foreground_height_m", &spec.foreground_height_m},
      {"standoff_m", &spec.standoff_m},                   {"foreground_offset_x_m", &spec.foreground_offset_x_m},
      {"foreground_offset_y_m", &spec.foreground_offset_y_m}};
  std::map<std::string, Bgr*> colours{{"foreground_colour", &spec.foreground_colour},
                                      {"background_colour", &spec.background_colour},
                                      {"surround_colour", &spec.surround_colour}};
  std::set<std::string> seen;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (line.empty()) continue;
    const auto space = line.find_first_of(" \t");
    const std::string loc = where + ":" + std::to_string(line_no);
    if (space == std::string::npos)
      throw Error(ErrorKind::kCorrupt, loc, "expected 'key value', got '" + line + "'");
    const std::string key = line.substr(0, space);
    const std::string value = trim(line.substr(space));
    if (!seen.insert(key).second) throw Error(ErrorKind::kCorrupt, loc, "key '" + key + "' repeated");
    if (auto it = numbers.find(key); it != numbers.end()) {
      *it->second = parseNumber(value, loc, key);
    } else if (auto ct = colours.find(key); ct != colours.end()) {
      *ct->second = parseColour(value, loc, key);
    } else {
      throw Error(ErrorKind::kCorrupt, loc, "unknown key '" + key + "'");
    }
  }
  if (in.bad()) throw Error(ErrorKind::kIo, where, "read failed");
  std::string why;
  if (!spec.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, where, why);
  return spec;
}

std::string formatTargetSpec(const TargetSpec& spec) {
  std::ostringstream out;
  out << std::setprecision(17);
  out << "# semmap calibration target (docs/calibration.md)\n"
      << "background_width_m " << spec.background_width_m << "\n"
      << "background_height_m " << spec.background_height_m << "\n"
      << "foreground_width_m " << spec.foreground_width_m << "\n"
      << "foreground_height_m " << spec.foreground_height_m << "\n"
      << "standoff_m " << spec.standoff_m << "\n"
      << "foreground_offset_x_m " << spec.foreground_offset_x_m << "\n"
      << "foreground_offset_y_m " << spec.foreground_offset_y_m << "\n"
      << "foreground_colour " << formatColour(spec.foreground_colour) << "\n"
      << "background_colour " << formatColour(spec.background_colour) << "\n"
      << "surround_colour " << formatColour(spec.surround_colour) << "\n";
  return out.str();
}

Eigen::Vector2d rectangleSize(const TargetSpec& spec, int rect) {
  return rect == 0 ? Eigen::Vector2d(spec.background_width_m, spec.background_height_m)
                   : Eigen::Vector2d(spec.foreground_width_m, spec.foreground_height_m);
}

TargetCorners modelCorners(const TargetSpec& spec) {
  TargetCorners c;
  for (int rect = 0; rect < 2; ++rect) {
    const Eigen::Vector2d half = 0.5 * rectangleSize(spec, rect);
    const Eigen::Vector3d centre =
        rect == 0 ? Eigen::Vector3d::Zero()
                  : Eigen::Vector3d(spec.foreground_offset_x_m, spec.foreground_offset_y_m, spec.standoff_m);
    c[cornerIndex(rect, 0)] = centre + Eigen::Vector3d(-half.x(), half.y(), 0);
    c[cornerIndex(rect, 1)] = centre + Eigen::Vector3d(half.x(), half.y(), 0);
    c[cornerIndex(rect, 2)] = centre + Eigen::Vector3d(half.x(), -half.y(), 0);
    c[cornerIndex(rect, 3)] = centre + Eigen::Vector3d(-half.x(), -half.y(), 0);
  }
  return c;
}

TargetCorners transformCorners(const Eigen::Isometry3d& T_sensor_target, const TargetCorners& corners) {
  TargetCorners out;
  for (int i = 0; i < kNumCorners; ++i) out[i] = T_sensor_target * corners[i];
  return out;
}

}  // namespace semmap::calib

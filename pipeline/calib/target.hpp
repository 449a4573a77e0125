#pragma once
// The 3D calibration target of Sec. 5.1 and its geometry.
//
// A foreground rectangle (red) is held at a fixed stand-off in front of a larger background
// rectangle (white), which is seen against a surround of a third colour (blue). Both rectangles
// are parallel; their edges are parallel too. The target file (data/targets/*.target) is plain
// `key value` lines with `#` comments; sizes in metres, colours as `B,G,R` 8-bit triples or one
// of the names red, white, blue, green, yellow, black.
//
// Target frame: origin at the background rectangle's centre, x to the right and y up as seen
// from the front (the side the sensors look at), z towards the viewer (out of the front face).
// The foreground rectangle lies in the plane z = standoff_m, centred at
// (foreground_offset_x_m, foreground_offset_y_m).
//
// Corner order used everywhere in pipeline/calib (TargetCorners): background top-left, top-right,
// bottom-right, bottom-left, then the foreground in the same order — "top-left" as seen from the
// front with the target upright. Sensors therefore identify corners by the up direction of their
// own frame; a target rolled by 45° or more is ambiguous and rejected.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <istream>
#include <string>

namespace semmap::calib {

/// 8-bit colour, OpenCV channel order.
struct Bgr {
  int b = 0, g = 0, r = 0;
  bool operator==(const Bgr&) const = default;
};

struct TargetSpec {
  /// Outer size of the background rectangle [m].
  double background_width_m = 1.20;
  double background_height_m = 0.90;
  /// Size of the foreground rectangle [m]; must fit inside the background.
  double foreground_width_m = 0.60;
  double foreground_height_m = 0.42;
  /// Distance between the two parallel planes [m], foreground in front.
  double standoff_m = 0.20;
  /// Centre of the foreground relative to the background's centre, in the target plane [m].
  /// An offset breaks the target's symmetry; zero is allowed (corners are then ordered by "up").
  double foreground_offset_x_m = 0.0;
  double foreground_offset_y_m = 0.0;
  /// Nominal surface colours as the camera sees them under neutral light.
  Bgr foreground_colour{40, 40, 200};   // red
  Bgr background_colour{235, 235, 235}; // white
  Bgr surround_colour{170, 90, 30};     // blue

  /// True when sizes are finite and positive and the foreground fits inside the background
  /// with a margin; `why` names the first bad key.
  bool isValid(std::string* why = nullptr) const;
  bool operator==(const TargetSpec&) const = default;
};

/// Parses a target file's text. Unknown keys, repeated keys, malformed numbers and invalid
/// geometry throw semmap::Error(kCorrupt / kInvalidArgument) naming `where` (the file name) and
/// the key. Keys absent from the file keep the defaults of TargetSpec.
TargetSpec parseTargetSpec(std::istream& in, const std::string& where);

/// Writes a target file that parseTargetSpec reads back to an equal spec.
std::string formatTargetSpec(const TargetSpec& spec);

/// The eight corners in the order described above.
using TargetCorners = std::array<Eigen::Vector3d, 8>;
inline constexpr int kNumCorners = 8;
/// Index of corner `k` (0..3) of rectangle `rect` (0 background, 1 foreground).
inline constexpr int cornerIndex(int rect, int k) { return rect * 4 + k; }

/// The corners in the target frame.
TargetCorners modelCorners(const TargetSpec& spec);

/// Width and height of rectangle `rect` (0 background, 1 foreground) [m].
Eigen::Vector2d rectangleSize(const TargetSpec& spec, int rect);

/// Maps the model corners through T_sensor_target.
TargetCorners transformCorners(const Eigen::Isometry3d& T_sensor_target, const TargetCorners& corners);

}  // namespace semmap::calib

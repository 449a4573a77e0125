#pragma once
// The calibration target in the camera image (Sec. 5.1, image branch).
//
// The rectangles' outlines are segmented by colour — the foreground (red) region surrounded by
// the background colour (white), and the background region seen against the surround (blue) —
// as quadrilaterals. Each quadrilateral side is then located to sub-pixel accuracy: along many
// profiles across the side, the point where the colour is halfway between the two sides' colours
// (anti-aliased edges mix linearly) is an edge sample; a line is fitted to the samples (after
// removing lens distortion) and adjacent lines intersect in the corners. The homography of each
// known rectangle gives its pose, and so its 3D corners, up to a scale that the known size fixes
// (Zhang 2000's decomposition); the eight corners are finally refined jointly under the target's
// geometry (corner_refine.hpp) against the detected image corners.
//
// Preconditions: the target is fully in view, upright within ±45° of the image's up direction
// (−v), and seen against its surround colour; nothing else of the foreground's colour touches it.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>
#include <string>

#include "pipeline/calib/corner_refine.hpp"
#include "pipeline/calib/target.hpp"
#include "pipeline/camera.hpp"

namespace semmap::calib {

struct ImageTargetOptions {
  /// A pixel takes the nearest of the three target colours when within this distance in CIE Lab
  /// (ΔE, lightness weighted as below), else it is "other".
  double colour_tolerance = 32.0;
  /// Weight of the lightness difference: shading changes lightness more than hue.
  double lightness_weight = 0.6;
  /// Foreground candidates smaller than this are ignored [px²].
  int min_foreground_area_px = 120;
  /// A foreground candidate needs this fraction of a band around it to be background-coloured.
  double min_surround_fraction = 0.6;
  /// Polygon approximation tolerance as a fraction of the outline's perimeter.
  double polygon_epsilon_fraction = 0.03;
  /// Spacing of the profiles along a side [px], and their half-length across it [px].
  double profile_spacing_px = 1.5;
  double profile_half_length_px = 4.0;
  /// Profiles closer than this fraction of the side's length to a corner are skipped (the
  /// other side's edge bends the profile there).
  double corner_exclusion_fraction = 0.08;
  /// A line corner may move at most this far from the polygon's vertex [px].
  double max_corner_shift_px = 6.0;
  /// The target must face the camera: its normal within this of the line of sight [deg].
  double max_incidence_deg = 70.0;
  /// 1σ of a detected corner in the refinement [px].
  double corner_sigma_px = 0.3;
  CornerRefineOptions refine;

  bool isValid(std::string* why = nullptr) const;
};

struct ImageTargetResult {
  bool ok = false;
  std::string failure;
  TargetCorners corners{};          // refined, camera frame [m]
  TargetCorners initial_corners{};  // from the two homographies
  /// Detected corners in (distorted) image pixels, corner order of target.hpp.
  std::array<Eigen::Vector2d, kNumCorners> corners_px{};
  int edge_samples = 0;             // sub-pixel edge samples used by the eight line fits
  double line_rms_px = 0.0;         // RMS distance of the samples to their lines
  double reprojection_rms_px = 0.0; // refined corners projected vs detected corners
  CornerRefineResult refine;
};

ImageTargetResult detectImageTarget(const cv::Mat& image_bgr, const CameraModel& camera, const TargetSpec& spec,
                                    const ImageTargetOptions& options = {});

/// Undistorted normalised coordinates (x/z, y/z) of a (distorted) pixel; inverse of
/// CameraModel::project for points at z = 1.
Eigen::Vector2d undistortPixel(const CameraModel& camera, const Eigen::Vector2d& uv);

/// Pose T_camera_rect of a planar rectangle (x right, y up, z towards the camera, origin at its
/// centre) from its corners tl, tr, br, bl in undistorted normalised coordinates and its size [m].
/// Returns false when the homography is degenerate.
bool rectanglePoseFromHomography(const std::array<Eigen::Vector2d, 4>& normalised, const Eigen::Vector2d& size_m,
                                 Eigen::Isometry3d* T_camera_rect);

}  // namespace semmap::calib

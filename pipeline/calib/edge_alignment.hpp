#pragma once
// Targetless calibration score: how well the scan's depth edges line up with the image's edges
// (Levinson & Thrun, "Automatic Online Calibration of Cameras and Lasers", RSS 2013).
//
// Image side: an edge image E (per pixel the largest absolute grey-level difference to its eight
// neighbours), normalised to [0,1] and spread by an inverse distance transform
//     D(p) = α E(p) + (1 − α) max_q E(q) · γ^{d(p,q)},   d = chessboard distance [px],
// so that a point near but not on an edge still scores, and the score is smooth in the
// extrinsic. Laser side: points at depth discontinuities — a return whose neighbour along its
// scan line, or in the adjacent laser at the same azimuth, is farther by more than a threshold —
// weighted by the jump X = (Δr)^½ and by nearness (only the near side of a jump is an edge the
// camera sees). The score of an extrinsic T is the weighted mean of D over those points projected
// with T; misaligned extrinsics score lower.
//
// Steps between lasers matter: scan-line steps only mark vertical image edges, which leave the
// tilt free to trade against the vertical offset. Each edge point is placed where the occluding
// contour most likely is (part-way across the angular gap to its far neighbour), and scans are
// de-skewed; both are systematic offsets of a pixel or two that, through the weak parallax of
// far points, bias the translation by centimetres (docs/calibration.md, "Drift check").
//
// Why edges rather than mutual information (Pandey et al. 2012): the score needs no intensity
// calibration of the lidar, and depth discontinuities are where camera edges are most reliable.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/calib/scan_rings.hpp"
#include "pipeline/camera.hpp"
#include "pipeline/frame.hpp"

namespace semmap::calib {

struct EdgeAlignmentOptions {
  /// Images are downscaled by this factor first (speed; the transform's reach is in these pixels).
  double image_scale = 0.5;
  /// Gaussian blur σ applied to the downscaled grey image before differencing [px]; 0 = none.
  double blur_px = 0.7;
  /// α and γ of the inverse distance transform (Levinson & Thrun use 1/3 and 0.98).
  double idt_alpha = 1.0 / 3.0;
  double idt_gamma = 0.98;
  /// σ of the local mean of D subtracted from it [px of the full image]; 0 = off.
  double density_sigma_px = 0.0;
  /// A return is a depth edge when a scan-line neighbour is farther by at least this [m].
  double min_depth_jump_m = 0.5;
  /// Only clean step edges count: the returns on either side of a jump must continue their
  /// surfaces within this fraction of their range (0 = any jump counts).
  double clean_step_fraction = 0.05;
  /// Each edge point is moved this fraction of the angular gap towards its farther neighbour
  /// (0.5 = the expected position of the occluding contour if returns were points; 0 = at the
  /// near return), along a ring and between rings. A beam is a spot, not a ray: a return still
  /// comes from the near object while part of the spot hits it, which pushes the near return
  /// outwards by about half the spot. Along a ring the spot is about as wide as the azimuth step,
  /// so the two offsets cancel (0 measured best on KITTI; 0.25 / 0.5 added a 0.2–0.6° roll);
  /// between lasers the spacing is several spots, and half of it remains.
  double ring_gap_fraction = 0.0;
  double laser_gap_fraction = 0.5;
  /// Also use steps between vertically adjacent lasers (horizontal image edges).
  bool vertical_edges = true;
  /// Between lasers a step must be at least this many times the range change along either
  /// continuing surface (rejects the ground, whose range grows steadily from beam to beam).
  double vertical_step_contrast = 3.0;
  /// Edge weights are √Δr · (reference_range_m / r)^range_weight_exponent: near edges pin the
  /// translation (their parallax grows as 1/r), while a pixel-level bias of the edge positions
  /// maps to a translation error growing with r — so near edges deserve more weight.
  double range_weight_exponent = 1.0;
  double reference_range_m = 10.0;
  /// Points nearer or farther than this are not used [m].
  double min_range_m = 2.0;
  double max_range_m = 50.0;
  /// At most this many edge points per frame (a deterministic subsample).
  int max_edge_points = 4000;
  /// Edge points are kept if they project inside the image grown by this fraction of its size
  /// with the frame's own extrinsic: perturbed extrinsics must still see them.
  double frustum_margin_fraction = 0.1;
  /// How prepareEdgeFrames (drift_refine.hpp) de-skews the scans of a drive (see SweepMotion):
  ///  kPoses — with the lidar's velocity from neighbouring frames' poses, when the frames carry
  ///           poses and stamps less than max_pose_gap_s apart (the default);
  ///  kScan  — with the velocity each scan shows where its sweep starts and ends
  ///           (sweep_motion.hpp), where that is determined: for scans without poses;
  ///  kAuto  — first ask the scans whether they are skewed at all: if the seams of the frames that
  ///           show one are still (|v| below a third of the poses' speed, poses at >= 1 m/s), the
  ///           data are motion-compensated already and nothing is done; otherwise as kScan, with
  ///           kPoses for frames whose seam tells nothing;
  ///  kOff.
  /// KITTI's scans are compensated by the provider; kPoses then adds an azimuth-dependent shift of
  /// about ±1 cm at the image's edges (2.4 m/s), which moves the weakly constrained forward optimum
  /// by ~2 cm (docs/calibration.md, "Sweep skew" gives both sets of numbers).
  enum class Deskew { kOff, kPoses, kScan, kAuto };
  Deskew deskew = Deskew::kPoses;
  double max_pose_gap_s = 0.5;
  double sweep_period_s = 0.1;
  ScanRingOptions rings;

  bool isValid(std::string* why = nullptr) const;
};

/// One frame prepared for scoring: the spread edge image and the weighted depth-edge points.
struct EdgeFrame {
  cv::Mat1f idt;                           // D at the downscaled resolution
  CameraModel camera;                      // scaled to idt's size
  std::vector<Eigen::Vector3f> points;     // lidar frame [m]
  std::vector<float> weights;              // (Δr)^½ · (reference_range_m / r)^range_weight_exponent
  double weight_sum = 0.0;
};

/// Motion of the lidar during its sweep, to undo the skew of a moving vehicle's scan: a return
/// at azimuth a was measured at t = −a / ω after the image (the sensor spins clockwise seen from
/// above and the camera fires as it faces forward, as on KITTI's HDL-64E), when the lidar had
/// moved by v·t.
struct SweepMotion {
  Eigen::Vector3d velocity_lidar_mps = Eigen::Vector3d::Zero();  // lidar-frame velocity [m/s]
  double period_s = 0.1;                                         // one revolution [s]
};

/// Precondition: frame has an image and a scan, and its camera is valid. Depth edges are kept
/// when they project near the image with `T_reference` (see frustum_margin_fraction); `motion`,
/// when given, de-skews them to the image's instant.
EdgeFrame prepareEdgeFrame(const Frame& frame, const Eigen::Isometry3d& T_reference,
                           const EdgeAlignmentOptions& options = {}, const std::optional<SweepMotion>& motion = {});

/// Weighted mean of D over the frame's edge points projected with T_camera_lidar, in [0, 1];
/// points leaving the image score 0. Thread-safe.
double edgeScore(const EdgeFrame& frame, const Eigen::Isometry3d& T_camera_lidar);

/// Mean of edgeScore over frames.
double edgeScore(const std::vector<EdgeFrame>& frames, const Eigen::Isometry3d& T_camera_lidar);

/// The drift score of one frame under an extrinsic, with default options: the edge-alignment
/// score above, in [0, 1], higher is better aligned. Its absolute value depends on the scene;
/// watch it over time (a drop means the sensors moved) or compare extrinsics on the same frames.
/// Returns NaN when the frame lacks an image or scan or has no depth edges in view.
double driftScore(const Frame& frame, const Eigen::Isometry3d& T_camera_lidar);

/// The image half on its own (exposed for tests): E normalised to [0,1] and its transform D.
cv::Mat1f edgeImage(const cv::Mat& image_bgr, double blur_px);
cv::Mat1f inverseDistanceTransform(const cv::Mat1f& edges, double alpha, double gamma);

}  // namespace semmap::calib

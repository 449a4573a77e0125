#pragma once
// A synthetic street with exact ground truth for map-store tests and benchmarks: a road
// (tarmac) between pavements, a brick wall on the left (+y), a concrete wall on the right
// (−y), parked vehicles and bushes, scanned by a 32-beam lidar driving along +x. Labels are
// the truth corrupted like a calibrated segment-voting classifier errs: whole 2 m patches of
// one class are mislabelled together in a frame (independently across frames), and a patch
// labelled with confidence p is right with probability p. Deterministic for a seed.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/labelled_scan.hpp"

namespace semmap::test {

struct StreetParams {
  double length_m = 60.0;      // street length along x
  double step_m = 1.0;         // distance driven between frames
  int beams = 32;              // lidar beams spread over +2° .. −24.9°
  double azimuth_step_deg = 0.5;
  double max_range_m = 40.0;
  double range_noise_m = 0.01;  // 1σ
  double patch_error_rate = 0.3;  // mean probability a 2 m patch is mislabelled in one frame
  std::uint64_t seed = 1;
  GeoPoint origin{51.75197, -1.25775, 110.0};
};

struct SyntheticFrame {
  LabelledScan scan;             // noisy labels
  Pose pose;                     // exact pose, ENU at params.origin
  std::vector<ClassId> truth;    // per point
};

class StreetScene {
 public:
  explicit StreetScene(const StreetParams& params);
  std::size_t frames() const;
  SyntheticFrame frame(std::size_t i) const;
  const StreetParams& params() const { return params_; }

 private:
  StreetParams params_;
  struct Box {
    Eigen::AlignedBox3d box;
    ClassId cls;
  };
  std::vector<Box> boxes_;
  /// Nearest hit along the ray, or false; writes range and class.
  bool cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t, ClassId* cls) const;
};

/// A labelled scan of `points_lidar` whose labels are `truth` corrupted like a segment-voting
/// classifier errs (see the file comment): one decision per (frame, 2 m world cell, true class)
/// with probability `patch_error_rate`, posteriors of random strength. Ignored truth labels are
/// dropped; labels naming inner nodes are replaced by their first leaf. `kept` (optional) gets
/// the truth of the points kept. Deterministic for (seed, frame_index).
LabelledScan noisyScan(const PointMatrix& points_lidar, const std::vector<ClassId>& truth,
                       const Eigen::Isometry3d& T_world_lidar, std::size_t frame_index, std::uint64_t seed,
                       double patch_error_rate, const ClassSet& classes, std::vector<ClassId>* kept = nullptr);

/// Per-class intersection-over-union of predicted vs true labels (kIgnored entries skipped).
struct IouReport {
  std::vector<double> iou;  // per leaf, NaN when the class never occurs
  double mean = 0;          // over classes that occur
};
IouReport computeIou(const std::vector<ClassId>& truth, const std::vector<ClassId>& predicted, std::size_t num_classes);

}  // namespace semmap::test

#pragma once
// The pipeline's output for one frame: every laser point that the camera sees, with its class
// posterior, arg-max class and image segment. This is what the map store fuses.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/frame.hpp"

namespace semmap {

/// Wall-clock time spent in each stage of Labeller::label, in the paper's Table 8 terms.
struct StageTimings {
  std::vector<std::pair<std::string, double>> ms;  // stage name → milliseconds, in order
  void add(const std::string& stage, double milliseconds) { ms.emplace_back(stage, milliseconds); }
  double total() const {
    double t = 0;
    for (const auto& s : ms) t += s.second;
    return t;
  }
};

struct LabelledScan {
  std::int64_t stamp_ns = 0;
  std::string frame_id;
  /// The labelled points (a subset of the frame's), lidar frame.
  PointMatrix points_lidar;
  /// Row of each labelled point in Frame::points_lidar.
  std::vector<std::uint32_t> source_index;
  /// Arg-max (after voting) leaf class of each point.
  std::vector<ClassId> class_id;
  /// N × numLeaves() posteriors p(C | features), rows sum to 1.
  Eigen::MatrixXf posterior;
  /// Image segment of each point (-1 when the point was not voted).
  std::vector<std::int32_t> segment_id;
  StageTimings timings;

  std::size_t size() const { return class_id.size(); }
};

}  // namespace semmap

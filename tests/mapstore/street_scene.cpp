#include "tests/mapstore/street_scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/splitmix64.hpp"

namespace semmap::test {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr ClassId kTarmac{0}, kPavement{1}, kBrick{4}, kConcrete{6}, kFoliage{8}, kVehicle{9};

double uniform(std::uint64_t& state) { return double((state = splitmix64(state)) >> 11) / double(1ull << 53); }
double gaussian(std::uint64_t& state) {
  const double u1 = std::max(uniform(state), 1e-12), u2 = uniform(state);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * kPi * u2);
}

bool rayBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::AlignedBox3d& b, double* t) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (o[a] < b.min()[a] || o[a] > b.max()[a]) return false;
      continue;
    }
    double ta = (b.min()[a] - o[a]) / d[a], tb = (b.max()[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  *t = t0;
  return t0 > 0;
}

}  // namespace

StreetScene::StreetScene(const StreetParams& p) : params_(p) {
  const double x0 = -40, x1 = p.length_m + 40;  // the street runs on beyond the drive
  // Road and pavements are thin slabs so that one ray-box routine handles every primitive.
  boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x0, -4, -0.3), Eigen::Vector3d(x1, 4, 0.0)), kTarmac});
  boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x0, 4, -0.3), Eigen::Vector3d(x1, 7.5, 0.15)), kPavement});
  boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x0, -7.5, -0.3), Eigen::Vector3d(x1, -4, 0.15)), kPavement});
  boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x0, 7.5, -0.3), Eigen::Vector3d(x1, 8.0, 8.0)), kBrick});
  boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x0, -8.0, -0.3), Eigen::Vector3d(x1, -7.5, 8.0)), kConcrete});
  for (double x = x0 + 5; x < x1; x += 15)
    boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x, 2.0, 0.0), Eigen::Vector3d(x + 4.2, 3.8, 1.5)), kVehicle});
  for (double x = x0 + 12; x < x1; x += 20)
    boxes_.push_back({Eigen::AlignedBox3d(Eigen::Vector3d(x, -7.4, 0.15), Eigen::Vector3d(x + 2.0, -6.2, 1.4)), kFoliage});
}

std::size_t StreetScene::frames() const { return static_cast<std::size_t>(params_.length_m / params_.step_m) + 1; }

bool StreetScene::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t, ClassId* cls) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& b : boxes_) {
    double tb;
    if (rayBox(o, d, b.box, &tb) && tb < best) {
      best = tb;
      *cls = b.cls;
    }
  }
  *t = best;
  return std::isfinite(best);
}

SyntheticFrame StreetScene::frame(std::size_t i) const {
  SyntheticFrame f;
  const Eigen::Vector3d sensor(double(i) * params_.step_m, -1.0, 1.73);
  f.pose.T_world_lidar = Eigen::Translation3d(sensor) * Eigen::AngleAxisd(0.02 * std::sin(0.1 * double(i)), Eigen::Vector3d::UnitZ());
  f.pose.source = "synthetic";
  f.pose.enu_origin = params_.origin;
  std::vector<Eigen::Vector4f> pts;
  std::uint64_t rng = splitmix64(params_.seed * 1000003ull + i);
  const Eigen::Matrix3d R = f.pose.T_world_lidar.linear();
  const int columns = static_cast<int>(std::round(360.0 / params_.azimuth_step_deg));
  for (int b = 0; b < params_.beams; ++b) {
    const double elev = (2.0 - 26.9 * b / std::max(1, params_.beams - 1)) * kPi / 180;
    for (int c = 0; c < columns; ++c) {
      const double az = c * params_.azimuth_step_deg * kPi / 180;
      const Eigen::Vector3d d_lidar(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az), std::sin(elev));
      double t;
      ClassId cls;
      if (!cast(sensor, R * d_lidar, &t, &cls) || t > params_.max_range_m) continue;
      t += params_.range_noise_m * gaussian(rng);
      const Eigen::Vector3d p = d_lidar * t;
      pts.emplace_back(float(p.x()), float(p.y()), float(p.z()), 0.5f);
      f.truth.push_back(cls);
    }
  }
  PointMatrix points(static_cast<Eigen::Index>(pts.size()), 4);
  for (std::size_t k = 0; k < pts.size(); ++k) points.row(static_cast<Eigen::Index>(k)) = pts[k].transpose();
  f.scan = noisyScan(points, f.truth, f.pose.T_world_lidar, i, params_.seed, params_.patch_error_rate,
                     ClassSet::defaultSet());
  f.scan.stamp_ns = static_cast<std::int64_t>(i) * 100'000'000 + 1'000'000'000;
  f.scan.frame_id = "street#" + std::to_string(i);
  return f;
}

LabelledScan noisyScan(const PointMatrix& points_lidar, const std::vector<ClassId>& truth,
                       const Eigen::Isometry3d& T_world_lidar, std::size_t frame_index, std::uint64_t seed,
                       double patch_error_rate, const ClassSet& classes, std::vector<ClassId>* kept) {
  const std::size_t k_leaves = classes.numLeaves();
  std::vector<Eigen::Index> rows;
  std::vector<ClassId> leaf_truth;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    if (truth[k].isIgnored() || !classes.contains(truth[k])) continue;
    ClassId leaf = truth[k];
    for (std::size_t c = 0; c < k_leaves && !classes.info(leaf).is_leaf; ++c)
      if (classes.covers(truth[k], ClassId(std::uint8_t(c)))) leaf = ClassId(std::uint8_t(c));
    rows.push_back(static_cast<Eigen::Index>(k));
    leaf_truth.push_back(leaf);
  }
  const std::size_t n = rows.size();
  LabelledScan scan;
  scan.points_lidar.resize(static_cast<Eigen::Index>(n), 4);
  scan.posterior.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(k_leaves));
  scan.class_id.resize(n);
  scan.source_index.resize(n);
  scan.segment_id.assign(n, -1);
  std::uint64_t rng = splitmix64(seed * 1000003ull + frame_index * 7 + 1);
  for (std::size_t k = 0; k < n; ++k) {
    const auto row = static_cast<Eigen::Index>(k);
    scan.points_lidar.row(row) = points_lidar.row(rows[k]);
    scan.source_index[k] = static_cast<std::uint32_t>(rows[k]);
    // Errors come in patches: one decision per (frame, 2 m cell, true class).
    const Eigen::Vector3d w = T_world_lidar * points_lidar.row(rows[k]).head<3>().transpose().cast<double>();
    std::uint64_t patch = splitmix64(seed ^ splitmix64(frame_index * 7919 + leaf_truth[k].value) ^
                              splitmix64(std::uint64_t(std::floor(w.x() / 2) + 1e6) * 31 + std::uint64_t(std::floor(w.y() / 2) + 1e6)) ^
                              splitmix64(std::uint64_t(std::floor(w.z() / 2) + 1e6)));
    // A calibrated classifier: the patch's confidence p is drawn around 1 − error rate and the
    // patch is right with probability p (Platt scaling makes confidences mean this).
    const double spread = std::min(0.5, 2.0 * patch_error_rate);
    const double p_right = std::clamp(1.0 - patch_error_rate + spread * (uniform(patch) - 0.5), 0.2, 1.0);
    ClassId shown = leaf_truth[k];
    if (uniform(patch) >= p_right)
      shown = ClassId(static_cast<std::uint8_t>((leaf_truth[k].value + 1 + std::uint64_t(uniform(patch) * double(k_leaves - 1))) % k_leaves));
    const double peak = std::clamp(p_right + 0.1 * (uniform(rng) - 0.5), 0.15, 0.99);
    double rest_total = 0;
    for (std::size_t c = 0; c < k_leaves; ++c) rest_total += scan.posterior(row, static_cast<Eigen::Index>(c)) = float(0.1 + uniform(rng));
    for (std::size_t c = 0; c < k_leaves; ++c) scan.posterior(row, static_cast<Eigen::Index>(c)) *= float((1 - peak) / rest_total);
    scan.posterior(row, shown.value) += float(peak);
    Eigen::Index arg;
    scan.posterior.row(row).maxCoeff(&arg);
    scan.class_id[k] = ClassId(static_cast<std::uint8_t>(arg));
  }
  if (kept) *kept = leaf_truth;
  return scan;
}

IouReport computeIou(const std::vector<ClassId>& truth, const std::vector<ClassId>& predicted, std::size_t num_classes) {
  std::vector<double> inter(num_classes, 0), uni(num_classes, 0), occurs(num_classes, 0);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (truth[i].isIgnored() || truth[i].value >= num_classes) continue;
    const std::size_t t = truth[i].value;
    occurs[t] += 1;
    const bool has_pred = !predicted[i].isIgnored() && predicted[i].value < num_classes;
    if (has_pred && predicted[i] == truth[i]) {
      inter[t] += 1;
      uni[t] += 1;
    } else {
      uni[t] += 1;
      if (has_pred) uni[predicted[i].value] += 1;
    }
  }
  IouReport r;
  r.iou.assign(num_classes, std::numeric_limits<double>::quiet_NaN());
  int counted = 0;
  for (std::size_t c = 0; c < num_classes; ++c)
    if (occurs[c] > 0) {
      r.iou[c] = inter[c] / uni[c];
      r.mean += r.iou[c];
      ++counted;
    }
  if (counted) r.mean /= counted;
  return r;
}

}  // namespace semmap::test

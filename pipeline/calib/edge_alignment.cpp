#include "pipeline/calib/edge_alignment.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <optional>
#include <opencv2/imgproc.hpp>

namespace semmap::calib {
namespace {

Eigen::Vector3d pointAt(const PointMatrix& p, std::uint32_t row) {
  return {double(p(row, 0)), double(p(row, 1)), double(p(row, 2))};
}

CameraModel scaledCamera(const CameraModel& cam, double s, int width, int height) {
  CameraModel c = cam;
  // Pixel centres: u' = s (u + ½) − ½.
  c.K(0, 0) *= s;
  c.K(1, 1) *= s;
  c.K(0, 1) *= s;
  c.K(0, 2) = s * (cam.K(0, 2) + 0.5) - 0.5;
  c.K(1, 2) = s * (cam.K(1, 2) + 0.5) - 0.5;
  c.width = width;
  c.height = height;
  return c;
}

struct EdgePoint {
  Eigen::Vector3d position;  // lidar frame [m], on the near return's range sphere (see edgePosition)
  float weight;
};

/// Where the occluding contour most likely is: the true edge lies anywhere in the angular gap
/// between the near return and its farther neighbour, so the near return alone sits inside the
/// object by half a beam spacing on average (≈ 1 px along a ring, ≈ 2.5 px between rings of an
/// HDL-64E seen by a KITTI camera), less what the beam's spot adds (see ring_gap_fraction).
/// Moving it the given fraction of the gap removes that bias.
Eigen::Vector3d edgePosition(const Eigen::Vector3d& near, const Eigen::Vector3d& far, double gap_fraction) {
  const double r = near.norm();
  const Eigen::Vector3d dir = (1.0 - gap_fraction) * near / r + gap_fraction * far.normalized();
  return r * dir.normalized();
}

/// Is (near at r, far neighbour at r_far) a clean step? Both sides must continue as surfaces:
/// the return before the near one (r_before) and the one beyond the far one (r_beyond) are at
/// similar ranges, and — with `contrast` > 0 — the jump dwarfs those continuations. Foliage, whose
/// ranges scatter, fails the first test; the ground seen by successive lasers, whose range grows
/// steadily from beam to beam, fails the second.
bool cleanStep(double r_before, double r, double r_far, double r_beyond, double fraction, double contrast) {
  if (fraction <= 0.0) return true;
  if (r_before < 0 || r_beyond < 0) return false;
  if (std::abs(r_before - r) > fraction * r || std::abs(r_beyond - r_far) > fraction * r_far) return false;
  const double jump = r_far - r;
  return contrast <= 0.0 || (contrast * std::abs(r_before - r) <= jump && contrast * std::abs(r_beyond - r_far) <= jump);
}

/// Near sides of clean depth steps along each scan line (vertical image edges).
void horizontalEdges(const PointMatrix& points, const ScanRings& rings, const EdgeAlignmentOptions& o,
                     std::vector<EdgePoint>* out) {
  for (const ScanRing& ring : rings.rings) {
    const auto& idx = ring.indices;
    const double max_gap = 3.0 * ring.azimuth_step_rad;
    for (std::size_t k = 0; k < idx.size(); ++k) {
      const Eigen::Vector3d p = pointAt(points, idx[k]);
      const double r = p.norm();
      if (r < o.min_range_m || r > o.max_range_m) continue;
      // Range of the neighbour one step along the ring (−1 past a gap or the end).
      auto rangeAt = [&](std::ptrdiff_t from, int step) {
        const std::ptrdiff_t j = from + step;
        if (j < 0 || j >= static_cast<std::ptrdiff_t>(idx.size())) return -1.0;
        if (std::abs(azimuthOf(points, idx[j]) - azimuthOf(points, idx[from])) > max_gap) return -1.0;
        return pointAt(points, idx[j]).norm();
      };
      const auto kk = static_cast<std::ptrdiff_t>(k);
      for (int side : {-1, 1}) {
        const double rj = rangeAt(kk, side);
        if (rj < 0 || rj - r < o.min_depth_jump_m) continue;
        if (!cleanStep(rangeAt(kk, -side), r, rj, rangeAt(kk + side, side), o.clean_step_fraction, 0.0)) continue;
        const Eigen::Vector3d far = pointAt(points, idx[static_cast<std::size_t>(kk + side)]);
        out->push_back({edgePosition(p, far, o.ring_gap_fraction), static_cast<float>(std::sqrt(rj - r))});
      }
    }
  }
}

/// Rows of each laser sorted by azimuth (all its revolutions merged), with the laser's step.
struct LaserColumn {
  std::vector<double> azimuth;
  std::vector<std::uint32_t> rows;
  double step_rad = 0.0;
};

std::vector<LaserColumn> laserColumns(const PointMatrix& points, const ScanRings& rings) {
  std::vector<LaserColumn> lasers(static_cast<std::size_t>(rings.numLasers()));
  std::vector<std::vector<std::pair<double, std::uint32_t>>> members(lasers.size());
  for (const ScanRing& ring : rings.rings) {
    auto& m = members[static_cast<std::size_t>(ring.laser)];
    for (std::uint32_t row : ring.indices) m.emplace_back(azimuthOf(points, row), row);
    lasers[static_cast<std::size_t>(ring.laser)].step_rad =
        std::max(lasers[static_cast<std::size_t>(ring.laser)].step_rad, ring.azimuth_step_rad);
  }
  for (std::size_t l = 0; l < lasers.size(); ++l) {
    std::sort(members[l].begin(), members[l].end());
    for (const auto& [az, row] : members[l]) lasers[l].azimuth.push_back(az), lasers[l].rows.push_back(row);
  }
  return lasers;
}

/// The row of `laser` nearest in azimuth to `az`, if within `tolerance_rad`.
std::optional<std::uint32_t> nearestInAzimuth(const LaserColumn& laser, double az, double tolerance_rad) {
  const auto& a = laser.azimuth;
  if (a.empty()) return std::nullopt;
  const auto it = std::lower_bound(a.begin(), a.end(), az);
  std::size_t best = a.size();
  double best_d = tolerance_rad;
  for (auto j : {it - a.begin() - 1, it - a.begin()}) {
    if (j < 0 || j >= static_cast<std::ptrdiff_t>(a.size())) continue;
    const double d = std::abs(a[static_cast<std::size_t>(j)] - az);
    if (d <= best_d) best_d = d, best = static_cast<std::size_t>(j);
  }
  if (best == a.size()) return std::nullopt;
  return laser.rows[best];
}

/// Near sides of clean depth steps between vertically adjacent lasers (horizontal image edges:
/// car roofs, eaves, the undersides of signs). Without them only the scan lines' steps — vertical
/// image edges — constrain the extrinsic, and tilt trades freely against the vertical offset.
void verticalEdges(const PointMatrix& points, const ScanRings& rings, const EdgeAlignmentOptions& o,
                   std::vector<EdgePoint>* out) {
  const std::vector<LaserColumn> lasers = laserColumns(points, rings);
  const int n = static_cast<int>(lasers.size());
  for (int l = 0; l < n; ++l) {
    const LaserColumn& column = lasers[static_cast<std::size_t>(l)];
    for (std::size_t k = 0; k < column.rows.size(); ++k) {
      const Eigen::Vector3d p = pointAt(points, column.rows[k]);
      const double r = p.norm();
      if (r < o.min_range_m || r > o.max_range_m) continue;
      const double az = column.azimuth[k];
      // Range of laser m at this azimuth (−1 if it has no return there).
      auto rangeOf = [&](int m, std::optional<std::uint32_t>* row = nullptr) {
        if (m < 0 || m >= n) return -1.0;
        const LaserColumn& c = lasers[static_cast<std::size_t>(m)];
        const auto hit = nearestInAzimuth(c, az, 1.5 * std::max(c.step_rad, column.step_rad));
        if (row) *row = hit;
        return hit ? pointAt(points, *hit).norm() : -1.0;
      };
      for (int side : {-1, 1}) {
        std::optional<std::uint32_t> far_row;
        const double rj = rangeOf(l + side, &far_row);
        if (rj < 0 || rj - r < o.min_depth_jump_m) continue;
        if (!cleanStep(rangeOf(l - side), r, rj, rangeOf(l + 2 * side), o.clean_step_fraction, o.vertical_step_contrast))
          continue;
        out->push_back({edgePosition(p, pointAt(points, *far_row), o.laser_gap_fraction), static_cast<float>(std::sqrt(rj - r))});
      }
    }
  }
}

std::vector<EdgePoint> depthEdges(const PointMatrix& points, const EdgeAlignmentOptions& o) {
  const ScanRings rings = buildScanRings(points, o.rings);
  std::vector<EdgePoint> out;
  horizontalEdges(points, rings, o, &out);
  if (o.vertical_edges) verticalEdges(points, rings, o, &out);
  return out;
}

}  // namespace

bool EdgeAlignmentOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(image_scale > 0.05 && image_scale <= 1.0)) return fail("image_scale must be in (0.05, 1]");
  if (!(blur_px >= 0.0)) return fail("blur_px must be >= 0");
  if (!(idt_alpha >= 0.0 && idt_alpha <= 1.0)) return fail("idt_alpha must be in [0, 1]");
  if (!(idt_gamma > 0.0 && idt_gamma < 1.0)) return fail("idt_gamma must be in (0, 1)");
  if (!(min_depth_jump_m > 0.0)) return fail("min_depth_jump_m must be > 0");
  if (!(min_range_m >= 0.0 && max_range_m > min_range_m)) return fail("min_range_m / max_range_m: need 0 <= min < max");
  if (max_edge_points < 10) return fail("max_edge_points must be >= 10");
  if (!(ring_gap_fraction >= 0.0 && ring_gap_fraction <= 1.0 && laser_gap_fraction >= 0.0 && laser_gap_fraction <= 1.0))
    return fail("ring_gap_fraction and laser_gap_fraction must be in [0, 1]");
  if (!(vertical_step_contrast >= 0.0)) return fail("vertical_step_contrast must be >= 0");
  if (!(range_weight_exponent >= 0.0 && reference_range_m > 0.0))
    return fail("range_weight_exponent must be >= 0 and reference_range_m > 0");
  if (!(max_pose_gap_s > 0.0) || !(sweep_period_s > 0.0)) return fail("max_pose_gap_s and sweep_period_s must be > 0");
  if (!(frustum_margin_fraction >= 0.0)) return fail("frustum_margin_fraction must be >= 0");
  return rings.isValid(why);
}

cv::Mat1f edgeImage(const cv::Mat& image_bgr, double blur_px) {
  cv::Mat grey;
  cv::cvtColor(image_bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Mat1f g;
  grey.convertTo(g, CV_32F, 1.0 / 255.0);
  if (blur_px > 0.0) cv::GaussianBlur(g, g, cv::Size(0, 0), blur_px);
  // Largest absolute difference to the 8 neighbours = max(dilate − g, g − erode).
  cv::Mat1f hi, lo;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::dilate(g, hi, kernel);
  cv::erode(g, lo, kernel);
  const cv::Mat up = hi - g, down = g - lo;
  cv::Mat e_any;
  cv::max(up, down, e_any);
  cv::Mat1f e = e_any;
  double max_val = 0.0;
  cv::minMaxLoc(e, nullptr, &max_val);
  if (max_val > 0.0) e /= max_val;
  return e;
}

cv::Mat1f inverseDistanceTransform(const cv::Mat1f& e, double alpha, double gamma) {
  // max_q E(q) γ^{chessboard(p,q)} by two raster passes: the chessboard metric's unit ball is
  // the 8-neighbourhood, so propagating γ·D from already-visited neighbours is exact.
  cv::Mat1f m = e.clone();
  const float g = static_cast<float>(gamma);
  const int rows = m.rows, cols = m.cols;
  for (int v = 0; v < rows; ++v)
    for (int u = 0; u < cols; ++u) {
      float best = m(v, u);
      if (u > 0) best = std::max(best, g * m(v, u - 1));
      if (v > 0) {
        best = std::max(best, g * m(v - 1, u));
        if (u > 0) best = std::max(best, g * m(v - 1, u - 1));
        if (u + 1 < cols) best = std::max(best, g * m(v - 1, u + 1));
      }
      m(v, u) = best;
    }
  for (int v = rows - 1; v >= 0; --v)
    for (int u = cols - 1; u >= 0; --u) {
      float best = m(v, u);
      if (u + 1 < cols) best = std::max(best, g * m(v, u + 1));
      if (v + 1 < rows) {
        best = std::max(best, g * m(v + 1, u));
        if (u + 1 < cols) best = std::max(best, g * m(v + 1, u + 1));
        if (u > 0) best = std::max(best, g * m(v + 1, u - 1));
      }
      m(v, u) = best;
    }
  return static_cast<float>(alpha) * e + static_cast<float>(1.0 - alpha) * m;
}

EdgeFrame prepareEdgeFrame(const Frame& frame, const Eigen::Isometry3d& T_reference, const EdgeAlignmentOptions& o,
                           const std::optional<SweepMotion>& motion) {
  assert(o.isValid());
  assert(frame.hasImage() && frame.hasScan() && frame.camera.isValid());
  EdgeFrame out;
  cv::Mat small;
  cv::resize(frame.image_bgr, small, cv::Size(), o.image_scale, o.image_scale, cv::INTER_AREA);
  out.idt = inverseDistanceTransform(edgeImage(small, o.blur_px), o.idt_alpha, o.idt_gamma);
  if (o.density_sigma_px > 0.0) {
    cv::Mat1f local;
    cv::GaussianBlur(out.idt, local, cv::Size(0, 0), o.density_sigma_px * o.image_scale);
    out.idt = out.idt - local;
  }
  out.camera = scaledCamera(frame.camera, double(small.cols) / frame.image_bgr.cols, small.cols, small.rows);

  const double margin = o.frustum_margin_fraction * std::max(out.camera.width, out.camera.height);
  std::vector<EdgePoint> edges;
  for (const EdgePoint& e : depthEdges(frame.points_lidar, o)) {
    Eigen::Vector2d uv;
    if (!out.camera.project(T_reference * e.position, &uv, 0.5)) continue;
    if (uv.x() < -margin || uv.y() < -margin || uv.x() > out.camera.width + margin || uv.y() > out.camera.height + margin)
      continue;
    edges.push_back(e);
  }
  // Deterministic, evenly spread subsample (the scan order interleaves the whole view).
  const std::size_t keep = std::min<std::size_t>(edges.size(), static_cast<std::size_t>(o.max_edge_points));
  for (std::size_t k = 0; k < keep; ++k) {
    const EdgePoint& e = edges[k * edges.size() / keep];
    Eigen::Vector3d p = e.position;
    if (motion) p += motion->velocity_lidar_mps * (-std::atan2(p.y(), p.x()) / (2.0 * M_PI) * motion->period_s);
    out.points.push_back(p.cast<float>());
    const float w = e.weight * static_cast<float>(std::pow(o.reference_range_m / e.position.norm(), o.range_weight_exponent));
    out.weights.push_back(w);
    out.weight_sum += w;
  }
  return out;
}

double edgeScore(const EdgeFrame& f, const Eigen::Isometry3d& T) {
  if (f.points.empty() || !(f.weight_sum > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const float fx = static_cast<float>(f.camera.K(0, 0)), fy = static_cast<float>(f.camera.K(1, 1));
  const float cx = static_cast<float>(f.camera.K(0, 2)), cy = static_cast<float>(f.camera.K(1, 2));
  const int w = f.idt.cols, h = f.idt.rows;
  double sum = 0.0;
  for (std::size_t i = 0; i < f.points.size(); ++i) {
    const Eigen::Vector3f p = R * f.points[i] + t;
    if (p.z() < 0.5f) continue;
    // Bilinear lookup keeps the score continuous in T (a nearest-pixel lookup makes it a staircase).
    const float u = fx * p.x() / p.z() + cx, v = fy * p.y() / p.z() + cy;
    if (!(u >= 0.0f && v >= 0.0f && u < w - 1 && v < h - 1)) continue;
    const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
    const float a = u - u0, b = v - v0;
    const float d = (1 - a) * (1 - b) * f.idt(v0, u0) + a * (1 - b) * f.idt(v0, u0 + 1) + (1 - a) * b * f.idt(v0 + 1, u0) +
                    a * b * f.idt(v0 + 1, u0 + 1);
    sum += f.weights[i] * d;
  }
  return sum / f.weight_sum;
}

double edgeScore(const std::vector<EdgeFrame>& frames, const Eigen::Isometry3d& T) {
  double sum = 0.0;
  int n = 0;
  for (const auto& f : frames) {
    const double s = edgeScore(f, T);
    if (std::isfinite(s)) sum += s, ++n;
  }
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : sum / n;
}

double driftScore(const Frame& frame, const Eigen::Isometry3d& T_camera_lidar) {
  if (!frame.hasImage() || !frame.hasScan() || !frame.camera.isValid()) return std::numeric_limits<double>::quiet_NaN();
  return edgeScore(prepareEdgeFrame(frame, T_camera_lidar), T_camera_lidar);
}

}  // namespace semmap::calib

#include "drivers/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pipeline/error.hpp"

namespace semmap {

namespace {

const cv::Scalar kUnlabelledGrey(150, 150, 150);

/// Jet colour of t in [0, 1] (blue → red), computed once as OpenCV's colour map.
cv::Scalar jet(double t) {
  static const cv::Mat lut = [] {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<std::uint8_t>(i) = static_cast<std::uint8_t>(i);
    cv::Mat colored;
    cv::applyColorMap(ramp, colored, cv::COLORMAP_JET);
    return colored;
  }();
  const int i = std::clamp(static_cast<int>(std::lround(t * 255.0)), 0, 255);
  const cv::Vec3b c = lut.at<cv::Vec3b>(i);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

cv::Scalar classColor(ClassId id, const ClassSet& classes) {
  if (id.isIgnored() || !classes.contains(id)) return kUnlabelledGrey;
  const Rgb c = classes.info(id).color;
  return {static_cast<double>(c.b), static_cast<double>(c.g), static_cast<double>(c.r)};
}

void requireLabels(const Frame& frame, const OverlayOptions& options) {
  if (options.color == DotColor::kLabel && frame.point_labels.size() != static_cast<std::size_t>(frame.points_lidar.rows()))
    throw Error(ErrorKind::kInvalidArgument, "--color label",
                "frame '" + frame.id + "' has no point labels (use --color depth or intensity)");
}

cv::Scalar dotColor(const Frame& frame, Eigen::Index i, double depth_m, const OverlayOptions& options,
                    const ClassSet& classes) {
  switch (options.color) {
    case DotColor::kLabel: return classColor(frame.point_labels[static_cast<std::size_t>(i)], classes);
    case DotColor::kIntensity: return jet(frame.points_lidar(i, 3));
    case DotColor::kDepth: break;
  }
  // Near points red, far points blue.
  return jet(1.0 - std::min(depth_m / options.max_depth_m, 1.0));
}

}  // namespace

DotColor parseDotColor(const std::string& name, const std::string& where) {
  if (name == "depth") return DotColor::kDepth;
  if (name == "label") return DotColor::kLabel;
  if (name == "intensity") return DotColor::kIntensity;
  throw Error(ErrorKind::kInvalidArgument, where, "'" + name + "' is not one of depth, label, intensity");
}

Rendering renderProjection(const Frame& frame, const OverlayOptions& options, const ClassSet& classes) {
  if (!frame.hasImage() || !frame.hasScan())
    throw Error(ErrorKind::kInvalidArgument, "frame '" + frame.id + "'", "projection needs an image and a scan");
  requireLabels(frame, options);
  Rendering out{frame.image_bgr.clone(), 0, "projection"};
  // Far points first so that near ones, which occlude them in reality, are drawn on top.
  std::vector<std::pair<double, Eigen::Index>> order;
  std::vector<Eigen::Vector2d> uv(static_cast<std::size_t>(frame.points_lidar.rows()));
  for (Eigen::Index i = 0; i < frame.points_lidar.rows(); ++i) {
    const Eigen::Vector3d p_camera =
        frame.T_camera_lidar * Eigen::Vector3d(frame.points_lidar.row(i).head<3>().cast<double>().transpose());
    if (!frame.camera.project(p_camera, &uv[static_cast<std::size_t>(i)], options.min_depth_m)) continue;
    const Eigen::Vector2d& px = uv[static_cast<std::size_t>(i)];
    if (px.x() < -0.5 || px.y() < -0.5 || px.x() > frame.image_bgr.cols - 0.5 || px.y() > frame.image_bgr.rows - 0.5) continue;
    order.emplace_back(p_camera.z(), i);
  }
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [depth, i] : order) {
    const Eigen::Vector2d& px = uv[static_cast<std::size_t>(i)];
    cv::circle(out.image_bgr, cv::Point(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y()))),
               options.dot_radius_px, dotColor(frame, i, depth, options, classes), cv::FILLED, cv::LINE_8);
  }
  out.points_drawn = order.size();
  return out;
}

Rendering renderBirdsEye(const Frame& frame, const OverlayOptions& options, const ClassSet& classes) {
  if (!frame.hasScan()) throw Error(ErrorKind::kInvalidArgument, "frame '" + frame.id + "'", "bird's-eye view needs a scan");
  requireLabels(frame, options);
  const int half = static_cast<int>(std::lround(options.birdseye_range_m / options.birdseye_m_per_px));
  const int size = 2 * half + 1;
  Rendering out{cv::Mat(size, size, CV_8UC3, cv::Scalar(20, 20, 20)), 0, "birdseye"};
  // Lidar (x forward, y left) → picture (column right, row down): forward is up, left is left.
  const auto toPixel = [&](double x_m, double y_m) {
    return cv::Point(half - static_cast<int>(std::lround(y_m / options.birdseye_m_per_px)),
                     half - static_cast<int>(std::lround(x_m / options.birdseye_m_per_px)));
  };
  constexpr double kGridStepM = 10.0;
  for (double d = -std::floor(options.birdseye_range_m / kGridStepM) * kGridStepM; d <= options.birdseye_range_m; d += kGridStepM) {
    cv::line(out.image_bgr, toPixel(d, -options.birdseye_range_m), toPixel(d, options.birdseye_range_m), cv::Scalar(60, 60, 60));
    cv::line(out.image_bgr, toPixel(-options.birdseye_range_m, d), toPixel(options.birdseye_range_m, d), cv::Scalar(60, 60, 60));
  }
  for (Eigen::Index i = 0; i < frame.points_lidar.rows(); ++i) {
    const double x = frame.points_lidar(i, 0), y = frame.points_lidar(i, 1);
    const cv::Point px = toPixel(x, y);
    if (px.x < 0 || px.y < 0 || px.x >= size || px.y >= size) continue;
    const cv::Scalar color = dotColor(frame, i, std::hypot(x, y), options, classes);
    out.image_bgr.at<cv::Vec3b>(px) = cv::Vec3b(static_cast<std::uint8_t>(color[0]), static_cast<std::uint8_t>(color[1]),
                                                static_cast<std::uint8_t>(color[2]));
    ++out.points_drawn;
  }
  // The lidar: a white triangle pointing forward.
  const std::vector<cv::Point> marker = {toPixel(2.0, 0.0), toPixel(-1.0, 1.0), toPixel(-1.0, -1.0)};
  cv::fillConvexPoly(out.image_bgr, marker, cv::Scalar(255, 255, 255));
  return out;
}

Rendering renderPixelLabels(const Frame& frame, const ClassSet& classes) {
  if (!frame.hasImage() || frame.pixel_labels.size() != frame.image_bgr.size() || frame.pixel_labels.type() != CV_8UC1)
    throw Error(ErrorKind::kInvalidArgument, "frame '" + frame.id + "'", "needs an image and pixel labels of its size");
  Rendering out{frame.image_bgr.clone(), 0, "pixel-labels"};
  for (int y = 0; y < out.image_bgr.rows; ++y) {
    const std::uint8_t* label = frame.pixel_labels.ptr<std::uint8_t>(y);
    cv::Vec3b* px = out.image_bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.image_bgr.cols; ++x) {
      const ClassId id(label[x]);
      if (id.isIgnored() || !classes.contains(id)) continue;
      const cv::Scalar c = classColor(id, classes);
      for (int k = 0; k < 3; ++k) px[x][k] = static_cast<std::uint8_t>((px[x][k] + static_cast<int>(c[k]) + 1) / 2);
      ++out.points_drawn;
    }
  }
  return out;
}

Rendering renderFrame(const Frame& frame, const OverlayOptions& options, const ClassSet& classes) {
  if (frame.hasImage() && frame.hasScan()) return renderProjection(frame, options, classes);
  if (frame.hasScan()) return renderBirdsEye(frame, options, classes);
  if (frame.hasImage() && !frame.pixel_labels.empty()) return renderPixelLabels(frame, classes);
  if (frame.hasImage()) return {frame.image_bgr.clone(), 0, "image"};
  throw Error(ErrorKind::kInvalidArgument, "frame '" + frame.id + "'", "has neither an image nor a scan");
}

}  // namespace semmap

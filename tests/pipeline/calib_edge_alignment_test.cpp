#include "pipeline/calib/edge_alignment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "pipeline/calib/extrinsic_error.hpp"

namespace semmap::calib {
namespace {

/// Posts (vertical rectangles facing the sensors) at several depths before a far wall, seen by a
/// 32-beam lidar and a camera 0.27 m ahead of it. Ray-cast here, independent of the simulators.
struct PostScene {
  struct Post {
    double x, y, half_width, grey;
  };
  std::vector<Post> posts = {{5, 1.2, 0.3, 0.9}, {7, -1.0, 0.4, 0.8}, {9, 2.5, 0.5, 0.85}, {12, -3.0, 0.6, 0.75},
                             {6, -2.5, 0.25, 0.95}, {15, 0.5, 0.8, 0.7}};
  double wall_x = 25.0;
  /// Vertical extent of the posts in the lidar frame [m] (the default reaches past the lidar's view).
  double post_bottom_z = -1.7, post_top_z = 1.5;

  /// Range along the unit ray from `o`, and the grey level there.
  std::optional<std::pair<double, double>> cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    std::optional<std::pair<double, double>> best;
    if (d.x() <= 1e-6) return best;
    for (const auto& p : posts) {
      const double t = (p.x - o.x()) / d.x();
      const Eigen::Vector3d q = o + t * d;
      if (t > 0 && std::abs(q.y() - p.y) <= p.half_width && q.z() > post_bottom_z && q.z() < post_top_z &&
          (!best || t < best->first))
        best = std::make_pair(t, p.grey);
    }
    if (!best) best = std::make_pair((wall_x - o.x()) / d.x(), 0.25);
    return best;
  }

  static CameraModel camera() {
    CameraModel c;
    c.K << 400, 0, 319.5, 0, 400, 119.5, 0, 0, 1;
    c.width = 640;
    c.height = 240;
    return c;
  }
  static Eigen::Isometry3d extrinsic() {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
    T.translation() = -(T.linear() * Eigen::Vector3d(0.27, 0.0, -0.08));
    return T;
  }

  Frame frame() const {
    Frame f;
    f.camera = camera();
    f.T_camera_lidar = extrinsic();
    const Eigen::Isometry3d T_lidar_camera = extrinsic().inverse();
    cv::Mat img(f.camera.height, f.camera.width, CV_8UC3);
    for (int v = 0; v < img.rows; ++v)
      for (int u = 0; u < img.cols; ++u) {
        double sum = 0;  // 2×2 supersampling for soft edges
        for (int s = 0; s < 4; ++s) {
          const Eigen::Vector2d uv(u - 0.25 + 0.5 * (s % 2), v - 0.25 + 0.5 * (s / 2));
          const Eigen::Vector3d d = (T_lidar_camera.linear() * f.camera.unproject(uv, 1.0)).normalized();
          sum += cast(T_lidar_camera.translation(), d)->second;
        }
        const auto g = static_cast<std::uint8_t>(255 * sum / 4);
        img.at<cv::Vec3b>(v, u) = cv::Vec3b(g, g, g);
      }
    f.image_bgr = img;
    std::vector<float> pts;
    for (int l = 0; l < 32; ++l) {
      const double el = (4.0 - 0.6 * l) * M_PI / 180;
      for (double az = -M_PI; az < M_PI; az += 0.2 * M_PI / 180) {
        const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        const auto hit = cast(Eigen::Vector3d::Zero(), d);
        if (!hit) continue;
        const Eigen::Vector3d p = hit->first * d;
        pts.insert(pts.end(), {float(p.x()), float(p.y()), float(p.z()), 0.5f});
      }
    }
    f.points_lidar = PointMatrix(static_cast<Eigen::Index>(pts.size() / 4), 4);
    std::copy(pts.begin(), pts.end(), f.points_lidar.data());
    return f;
  }
};

TEST(CalibEdgeAlignment, InverseDistanceTransformDecaysByGammaPerPixel) {
  cv::Mat1f e(21, 21, 0.0f);
  e(10, 10) = 1.0f;
  const double alpha = 0.25, gamma = 0.9;
  const cv::Mat1f d = inverseDistanceTransform(e, alpha, gamma);
  EXPECT_NEAR(d(10, 10), 1.0, 1e-6);
  for (int k = 1; k <= 10; ++k) {
    EXPECT_NEAR(d(10, 10 + k), (1 - alpha) * std::pow(gamma, k), 1e-5);
    EXPECT_NEAR(d(10 - k, 10 - k), (1 - alpha) * std::pow(gamma, k), 1e-5);  // chessboard distance
  }
}

TEST(CalibEdgeAlignment, EdgeImagePeaksAtAStep) {
  cv::Mat img(20, 40, CV_8UC3, cv::Scalar(30, 30, 30));
  img(cv::Rect(20, 0, 20, 20)).setTo(cv::Scalar(220, 220, 220));
  const cv::Mat1f e = edgeImage(img, 0.0);
  double max_val;
  cv::Point at;
  cv::minMaxLoc(e.row(10), nullptr, &max_val, nullptr, &at);
  EXPECT_FLOAT_EQ(static_cast<float>(max_val), 1.0f);
  EXPECT_TRUE(at.x == 19 || at.x == 20);
  EXPECT_EQ(e(10, 5), 0.0f);
}

TEST(CalibEdgeAlignment, TrueExtrinsicScoresBestAndDriftScoreIsPure) {
  const Frame f = PostScene{}.frame();
  const EdgeFrame prepared = prepareEdgeFrame(f, f.T_camera_lidar);
  ASSERT_GT(prepared.points.size(), 50u);
  const double truth = edgeScore(prepared, f.T_camera_lidar);
  for (int axis = 0; axis < 6; ++axis)
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d r = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
      if (axis < 3) r[axis] = sign * 1.0;
      else t[axis - 3] = sign * 0.1;
      EXPECT_GT(truth, edgeScore(prepared, perturbExtrinsic(f.T_camera_lidar, r, t))) << "axis " << axis << " sign " << sign;
    }
  EXPECT_DOUBLE_EQ(driftScore(f, f.T_camera_lidar), driftScore(f, f.T_camera_lidar));
  EXPECT_GT(driftScore(f, f.T_camera_lidar), driftScore(f, perturbExtrinsic(f.T_camera_lidar, {0, 1.5, 0}, Eigen::Vector3d::Zero())));
}

/// Posts whose tops the lidar sees (0.3 m above it): the steps between lasers there mark the
/// tops' horizontal image edges.
PostScene shortPosts() {
  PostScene scene;
  scene.post_top_z = 0.3;
  return scene;
}

/// Edge points on a post's top: inside its width, near its top height.
std::vector<Eigen::Vector3f> topEdges(const PostScene& scene, const EdgeFrame& f) {
  std::vector<Eigen::Vector3f> out;
  for (const auto& p : f.points)
    for (const auto& post : scene.posts)
      if (std::abs(p.x() - post.x) < 0.3 && std::abs(p.y() - post.y) < 0.5 * post.half_width &&
          std::abs(p.z() - scene.post_top_z) < 0.2)
        out.push_back(p);
  return out;
}

TEST(CalibEdgeAlignment, StepsBetweenLasersMarkPostTops) {
  const PostScene scene = shortPosts();
  const Frame f = scene.frame();
  EdgeAlignmentOptions across;
  EdgeAlignmentOptions along_only;
  along_only.vertical_edges = false;
  EXPECT_GT(topEdges(scene, prepareEdgeFrame(f, f.T_camera_lidar, across)).size(), 20u);
  EXPECT_TRUE(topEdges(scene, prepareEdgeFrame(f, f.T_camera_lidar, along_only)).empty());
}

TEST(CalibEdgeAlignment, EdgePointsMoveTowardsTheContour) {
  // The top ring on a post lies below its top by up to one beam spacing; half-way across the gap
  // to the beam above is, on average, nearer the true top.
  const PostScene scene = shortPosts();
  const Frame f = scene.frame();
  auto meanOffset = [&](double fraction) {
    EdgeAlignmentOptions o;
    o.laser_gap_fraction = fraction;
    const auto tops = topEdges(scene, prepareEdgeFrame(f, f.T_camera_lidar, o));
    double sum = 0.0;
    for (const auto& p : tops) sum += std::abs(p.z() - scene.post_top_z);
    return tops.empty() ? INFINITY : sum / static_cast<double>(tops.size());
  };
  const double at_return = meanOffset(0.0), half_way = meanOffset(0.5);
  EXPECT_TRUE(std::isfinite(at_return));
  EXPECT_LT(half_way, 0.7 * at_return);
}

TEST(CalibEdgeAlignment, TrueExtrinsicScoresBestWithPostTopsInView) {
  const Frame f = shortPosts().frame();
  const EdgeFrame prepared = prepareEdgeFrame(f, f.T_camera_lidar);
  const double truth = edgeScore(prepared, f.T_camera_lidar);
  for (int axis = 0; axis < 6; ++axis)
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d r = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
      if (axis < 3) r[axis] = sign * 0.5;
      else t[axis - 3] = sign * 0.05;
      EXPECT_GT(truth, edgeScore(prepared, perturbExtrinsic(f.T_camera_lidar, r, t))) << "axis " << axis << " sign " << sign;
    }
}

TEST(CalibEdgeAlignment, GroundSeenByCloseBeamsHasNoDepthEdges) {
  // Beams 0.15° apart on flat ground 1.7 m down: from beam to beam the range grows by 0.5–1 m but
  // by less than 5 %, so only the step-contrast test tells the ground from a step.
  Frame f = PostScene{}.frame();
  std::vector<float> pts;
  for (int l = 0; l < 34; ++l) {
    const double el = (-3.0 - 0.15 * l) * M_PI / 180;
    for (double az = -0.8; az < 0.8; az += 0.2 * M_PI / 180) {
      const double r = 1.7 / std::sin(-el);
      const Eigen::Vector3d p = r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      pts.insert(pts.end(), {float(p.x()), float(p.y()), float(p.z()), 0.5f});
    }
  }
  f.points_lidar = PointMatrix(static_cast<Eigen::Index>(pts.size() / 4), 4);
  std::copy(pts.begin(), pts.end(), f.points_lidar.data());
  EXPECT_TRUE(prepareEdgeFrame(f, f.T_camera_lidar).points.empty());
  EdgeAlignmentOptions no_contrast;
  no_contrast.vertical_step_contrast = 0.0;
  EXPECT_FALSE(prepareEdgeFrame(f, f.T_camera_lidar, no_contrast).points.empty());
}

TEST(CalibEdgeAlignment, NearEdgesWeighMore) {
  const Frame f = PostScene{}.frame();
  const EdgeFrame prepared = prepareEdgeFrame(f, f.T_camera_lidar);
  EdgeAlignmentOptions flat;
  flat.range_weight_exponent = 0.0;
  const EdgeFrame unweighted = prepareEdgeFrame(f, f.T_camera_lidar, flat);
  ASSERT_EQ(prepared.points.size(), unweighted.points.size());
  for (std::size_t i = 0; i < prepared.points.size(); ++i)
    EXPECT_NEAR(prepared.weights[i], unweighted.weights[i] * 10.0 / prepared.points[i].norm(), 1e-4 * unweighted.weights[i]);
}

TEST(CalibEdgeAlignment, FrameWithoutImageHasNoScore) {
  Frame f = PostScene{}.frame();
  f.image_bgr = cv::Mat();
  EXPECT_TRUE(std::isnan(driftScore(f, f.T_camera_lidar)));
}

TEST(CalibEdgeAlignment, OptionsValidation) {
  EdgeAlignmentOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.idt_gamma = 1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("idt_gamma"), std::string::npos);
  o = EdgeAlignmentOptions{};
  o.laser_gap_fraction = 1.5;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("laser_gap_fraction"), std::string::npos);
}

}  // namespace
}  // namespace semmap::calib

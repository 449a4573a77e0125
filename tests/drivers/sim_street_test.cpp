#include "drivers/sim/street.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "drivers/sim/gps_ins.hpp"
#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

/// Small images and a sparser lidar: for properties that do not depend on resolution.
const std::string kFast = "sim:street?width=310&height=94&beams=32&azimuth_step_deg=0.4";

SimStreetSource open(const std::string& uri) { return SimStreetSource(SimStreetParams::fromUri(uri), uri); }

using ::semmap::test::errorOf;

bool identical(const Frame& a, const Frame& b) {
  return a.stamp_ns == b.stamp_ns && a.id == b.id && cv::norm(a.image_bgr, b.image_bgr, cv::NORM_INF) == 0.0 &&
         cv::norm(a.pixel_labels, b.pixel_labels, cv::NORM_INF) == 0.0 && a.points_lidar == b.points_lidar &&
         a.point_labels == b.point_labels && a.T_camera_lidar.matrix() == b.T_camera_lidar.matrix() &&
         a.pose->T_world_lidar.matrix() == b.pose->T_world_lidar.matrix();
}

/// Share of lidar points that project into the image whose label equals the pixel's label.
double labelAgreement(const Frame& f, std::size_t* visible) {
  std::size_t agree = 0;
  *visible = 0;
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); ++i) {
    const Eigen::Vector3d p = f.T_camera_lidar * f.points_lidar.row(i).head<3>().transpose().cast<double>();
    Eigen::Vector2d uv;
    if (!f.camera.inFrustum(p) || !f.camera.project(p, &uv)) continue;
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    ++*visible;
    agree += f.pixel_labels.at<std::uint8_t>(v, u) == f.point_labels[static_cast<std::size_t>(i)].value;
  }
  return *visible ? static_cast<double>(agree) / static_cast<double>(*visible) : 0.0;
}

TEST(SimStreet, DescribesItselfAndFillsEveryField) {
  const SimStreetSource src = open("sim:street?frames=20&seed=3");
  const SourceInfo& info = src.info();
  EXPECT_EQ(info.format, "sim");
  EXPECT_EQ(info.path, "sim:street?frames=20&seed=3");
  EXPECT_EQ(src.size(), 20u);
  EXPECT_TRUE(info.has_images && info.has_scans && info.has_point_labels && info.has_pixel_labels && info.has_poses);
  EXPECT_EQ(info.image_width, 1242);
  EXPECT_EQ(info.image_height, 375);
  EXPECT_GT(info.points_per_scan, 100000u) << "an HDL-64E-like revolution";
  EXPECT_EQ(info.pose_source, "sim-gps-ins");
  ASSERT_TRUE(info.geo_origin);
  EXPECT_NEAR(info.geo_origin->lat_deg, 51.75, 0.01) << "Oxford";
  ASSERT_TRUE(info.true_T_camera_lidar);
  EXPECT_TRUE(info.true_T_camera_lidar->isApprox(src.trueTCameraLidar()));
  EXPECT_FALSE(info.calibration_summary.empty());

  const Frame f = src.frame(7);
  EXPECT_EQ(f.id, "sim:street#7");
  EXPECT_TRUE(f.hasImage() && f.hasScan());
  EXPECT_EQ(f.image_bgr.type(), CV_8UC3);
  EXPECT_EQ(f.pixel_labels.type(), CV_8UC1);
  EXPECT_EQ(f.pixel_labels.size(), f.image_bgr.size());
  EXPECT_EQ(f.point_labels.size(), static_cast<std::size_t>(f.points_lidar.rows()));
  EXPECT_TRUE(f.camera.isValid());
  EXPECT_NEAR(f.camera.K(0, 0), 721.5, 0.1);
  EXPECT_TRUE(f.T_camera_lidar.isApprox(src.trueTCameraLidar()));
  ASSERT_TRUE(f.pose);
  EXPECT_EQ(f.pose->source, "sim-gps-ins");
  ASSERT_TRUE(f.pose->enu_origin);
  EXPECT_TRUE((f.pose->covariance.diagonal().array() > 0).all());
  EXPECT_EQ(errorOf([&] { src.frame(20); }).kind(), ErrorKind::kNotFound);
  EXPECT_EQ(errorOf([&] { src.trueTWorldLidar(20); }).kind(), ErrorKind::kNotFound);
}

TEST(SimStreet, OpensThroughTheFactoryAndOpenSource) {
  const auto src = openSimStreet(kFast + "&frames=2");
  ASSERT_TRUE(src);
  EXPECT_EQ(src->size(), 2u);
  EXPECT_EQ(src->frame(1).image_bgr.cols, 310);
  const auto dispatched = openSource(kFast + "&frames=3&lidar=0");
  ASSERT_TRUE(dispatched);
  EXPECT_EQ(dispatched->info().format, "sim");
  EXPECT_EQ(dispatched->size(), 3u);
  EXPECT_EQ(errorOf([] { openSource("sim:street?frames=two"); }).where(), "frames");
}

TEST(SimStreet, FramesAreBitIdenticalForASeedAndDifferAcrossSeeds) {
  const SimStreetSource a = open(kFast + "&frames=5&seed=12"), b = open(kFast + "&frames=5&seed=12");
  const Frame fa = a.frame(3), fb = b.frame(3);
  EXPECT_TRUE(identical(fa, fb));
  EXPECT_TRUE(identical(fa, a.frame(3))) << "asking again gives the same frame";
  const Frame other = open(kFast + "&frames=5&seed=13").frame(3);
  EXPECT_GT(cv::norm(fa.image_bgr, other.image_bgr, cv::NORM_L1), 0.0);
  EXPECT_FALSE(fa.points_lidar.rows() == other.points_lidar.rows() && fa.points_lidar == other.points_lidar);
  EXPECT_FALSE(a.trueTCameraLidar().isApprox(open(kFast + "&frames=5&seed=13").trueTCameraLidar()));
}

TEST(SimStreet, ConcurrentFramesEqualSequentialOnes) {
  const SimStreetSource src = open(kFast + "&frames=4&seed=2");
  const Frame f1 = src.frame(1), f2 = src.frame(2);
  Frame c1, c2;
  std::thread t1([&] { c1 = src.frame(1); });
  std::thread t2([&] { c2 = src.frame(2); });
  t1.join();
  t2.join();
  EXPECT_TRUE(identical(f1, c1));
  EXPECT_TRUE(identical(f2, c2));
}

/// Every leaf class of the taxonomy appears in the scans and in the images of a short drive,
/// whatever the seed.
class SimStreetSeeds : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(SimStreetSeeds, EveryClassIsPresentInATwentyFrameDrive) {
  const SimStreetSource src = open(kFast + "&frames=20&seed=" + std::to_string(GetParam()));
  std::set<std::uint8_t> in_points, in_pixels;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Frame f = src.frame(i);
    for (ClassId id : f.point_labels) in_points.insert(id.value);
    for (int v = 0; v < f.pixel_labels.rows; ++v) {
      const auto* row = f.pixel_labels.ptr<std::uint8_t>(v);
      in_pixels.insert(row, row + f.pixel_labels.cols);
    }
  }
  const ClassSet& set = ClassSet::defaultSet();
  for (ClassId leaf : set.leaves()) {
    EXPECT_TRUE(in_points.count(leaf.value)) << set.info(leaf).name << " missing from the scans";
    EXPECT_TRUE(in_pixels.count(leaf.value)) << set.info(leaf).name << " missing from the images";
  }
  EXPECT_TRUE(in_pixels.count(kIgnored.value)) << "sky";
}

INSTANTIATE_TEST_SUITE_P(Seeds, SimStreetSeeds, ::testing::Values(1u, 2u, 3u));

TEST(SimStreet, PointLabelsAgreeWithPixelLabelsThroughTheExtrinsic) {
  const SimStreetSource src = open("sim:street?frames=20&seed=3");
  for (std::size_t i : {0u, 15u}) {
    const Frame f = src.frame(i);
    std::size_t visible = 0;
    const double agreement = labelAgreement(f, &visible);
    EXPECT_GT(visible, 15000u);
    EXPECT_GT(agreement, 0.95) << "frame " << i << ": " << visible << " visible points";
  }
}

/// Writes a frame, its labels in the taxonomy's colours and the labelled scan projected onto it
/// as PNGs — to look at (set SEMMAP_SIM_PNG_DIR to keep them) — and checks the image survives
/// the PNG round trip unchanged.
TEST(SimStreet, WritesViewablePngs) {
  const char* keep = std::getenv("SEMMAP_SIM_PNG_DIR");
  const std::string dir = keep && *keep ? std::string(keep) : test::tempDir("sim-png");
  const Frame f = open("sim:street?frames=20&seed=3").frame(10);
  const ClassSet& set = ClassSet::defaultSet();
  cv::Mat labels(f.pixel_labels.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int v = 0; v < labels.rows; ++v) {
    for (int u = 0; u < labels.cols; ++u) {
      const ClassId id(f.pixel_labels.at<std::uint8_t>(v, u));
      if (!set.contains(id)) continue;
      const Rgb c = set.info(id).color;
      labels.at<cv::Vec3b>(v, u) = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  cv::Mat overlay = f.image_bgr.clone();
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); ++i) {
    const Eigen::Vector3d p = f.T_camera_lidar * f.points_lidar.row(i).head<3>().transpose().cast<double>();
    Eigen::Vector2d uv;
    if (!f.camera.inFrustum(p) || !f.camera.project(p, &uv)) continue;
    const Rgb c = set.info(f.point_labels[static_cast<std::size_t>(i)]).color;
    overlay.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())), static_cast<int>(std::lround(uv.x()))) =
        cv::Vec3b(c.b, c.g, c.r);
  }
  ASSERT_TRUE(cv::imwrite(dir + "/sim_street_frame.png", f.image_bgr));
  ASSERT_TRUE(cv::imwrite(dir + "/sim_street_labels.png", labels));
  ASSERT_TRUE(cv::imwrite(dir + "/sim_street_scan.png", overlay));
  const cv::Mat back = cv::imread(dir + "/sim_street_frame.png", cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), f.image_bgr.size());
  EXPECT_EQ(cv::norm(back, f.image_bgr, cv::NORM_INF), 0.0);
}

TEST(SimStreet, NominalExtrinsicIsOffTheTruthByTheDocumentedAmount) {
  const SimStreetSource src = open(kFast + "&frames=2&seed=5&calib=nominal&calib_offset_deg=0.5&calib_offset_m=0.02");
  const Frame f = src.frame(0);
  EXPECT_TRUE(f.T_camera_lidar.isApprox(SimStreetSource::nominalTCameraLidar()));
  const Eigen::Isometry3d delta = SimStreetSource::nominalTCameraLidar().inverse() * src.trueTCameraLidar();
  const double angle_deg = Eigen::AngleAxisd(delta.linear()).angle() * 180.0 / M_PI;
  EXPECT_GT(angle_deg, 0.0);
  EXPECT_LE(angle_deg, std::sqrt(3.0) * 0.5 + 1e-9);
  EXPECT_LE(delta.translation().cwiseAbs().maxCoeff(), 0.02 + 1e-12);
  // Nominal geometry: camera 0.27 m ahead of and 0.08 m below the lidar, looking forward.
  const Eigen::Isometry3d T_lidar_camera = SimStreetSource::nominalTCameraLidar().inverse();
  EXPECT_TRUE(T_lidar_camera.translation().isApprox(Eigen::Vector3d(0.27, 0.0, -0.08)));
  EXPECT_TRUE((T_lidar_camera.linear() * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX()));
}

TEST(SimStreet, TrajectoryDrivesAlongTheStreetAtTenHertz) {
  const SimStreetSource src = open(kFast + "&frames=30&seed=4&speed_mps=12&lidar=0");
  EXPECT_NEAR(src.driveLength_m(), 29 * 1.2, 1e-9);
  EXPECT_TRUE(src.trueTWorldLidar(0).translation().head<2>().norm() < 2.5) << "starts near the ENU origin";
  for (std::size_t i = 1; i < src.size(); ++i) {
    const Eigen::Isometry3d a = src.trueTWorldLidar(i - 1), b = src.trueTWorldLidar(i);
    const Eigen::Vector3d step = b.translation() - a.translation();
    EXPECT_NEAR(step.head<2>().norm(), 1.2, 0.05) << "12 m/s at 10 Hz";
    EXPECT_GT(step.normalized().dot(a.linear().col(0)), 0.99) << "drives forward (lidar x)";
    EXPECT_NEAR(b.translation().z(), 1.73, 0.02);
  }
  EXPECT_EQ(src.frame(3).stamp_ns - src.frame(2).stamp_ns, 100'000'000);
}

TEST(SimStreet, LengthAndSpeedCombine) {
  // Length alone spreads the frames over it: a 1 km drive in 100 frames.
  const SimStreetSource km = open("sim:street?frames=100&length_m=1000&lidar=0");
  EXPECT_NEAR(km.driveLength_m(), 1000.0, 1e-6);
  EXPECT_NEAR(km.streetLength_m(), 1000.0, 1e-9);
  EXPECT_NEAR((km.trueTWorldLidar(99).translation() - km.trueTWorldLidar(0).translation()).norm(), 1000.0, 300.0);
  // Both: the street is longer than the drive.
  const SimStreetSource both = open("sim:street?frames=10&length_m=200&speed_mps=5&camera=0");
  EXPECT_NEAR(both.driveLength_m(), 4.5, 1e-9);
  EXPECT_NEAR(both.streetLength_m(), 200.0, 1e-9);
  // Conflicting: the drive would not fit.
  const Error e = errorOf([] { open("sim:street?frames=100&length_m=10&speed_mps=5"); });
  EXPECT_EQ(e.where(), "speed_mps");
}

TEST(SimStreet, PoseNoiseHasTheRequestedStatistics) {
  const SimStreetSource src =
      open("sim:street?frames=6000&speed_mps=0.05&gps_tau_s=0&gps_sigma_m=0.3&heading_sigma_deg=0.2&lidar=0");
  double sx = 0, sy = 0, sz = 0, sh = 0, mx = 0;
  const double n = static_cast<double>(src.size());
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Pose measured = src.measuredPose(i);
    const Eigen::Isometry3d truth = src.trueTWorldLidar(i);
    const Eigen::Vector3d e = measured.T_world_lidar.translation() - truth.translation();
    const double dh = std::remainder(sim::headingOf(measured.T_world_lidar) - sim::headingOf(truth), 2 * M_PI);
    sx += e.x() * e.x();
    sy += e.y() * e.y();
    sz += e.z() * e.z();
    sh += dh * dh;
    mx += e.x();
  }
  EXPECT_NEAR(std::sqrt(sx / n), 0.3, 0.015);
  EXPECT_NEAR(std::sqrt(sy / n), 0.3, 0.015);
  EXPECT_NEAR(std::sqrt(sz / n), 0.45, 0.025) << "vertical is 1.5x horizontal";
  EXPECT_NEAR(std::sqrt(sh / n) * 180 / M_PI, 0.2, 0.01);
  EXPECT_NEAR(mx / n, 0.0, 0.015);
  const Pose p = src.measuredPose(0);
  EXPECT_NEAR(p.covariance(0, 0), 0.09, 1e-12);
  EXPECT_NEAR(p.covariance(2, 2), 0.45 * 0.45, 1e-12);

  const SimStreetSource clean = open("sim:street?frames=5&noise=0&lidar=0");
  for (std::size_t i = 0; i < clean.size(); ++i) {
    EXPECT_TRUE(clean.measuredPose(i).T_world_lidar.isApprox(clean.trueTWorldLidar(i), 1e-12));
  }
}

TEST(SimStreet, NoiselessFramesHaveExactPointsAndCleanImages) {
  const SimStreetSource clean = open(kFast + "&frames=2&noise=0&seed=6");
  const SimStreetSource noisy = open(kFast + "&frames=2&seed=6");
  const Frame a = clean.frame(1), b = noisy.frame(1);
  EXPECT_EQ(cv::norm(a.pixel_labels, b.pixel_labels, cv::NORM_INF), 0.0) << "noise never changes the scene";
  EXPECT_GT(cv::norm(a.image_bgr, b.image_bgr, cv::NORM_L1), 0.0);
  EXPECT_GT(a.points_lidar.rows(), b.points_lidar.rows()) << "no dropouts without noise";
}

TEST(SimStreet, CameraOrLidarCanBeSwitchedOff) {
  const Frame scan_only = open(kFast + "&frames=1&camera=0").frame(0);
  EXPECT_FALSE(scan_only.hasImage());
  EXPECT_TRUE(scan_only.hasScan());
  EXPECT_TRUE(scan_only.pixel_labels.empty());
  const SimStreetSource images = open(kFast + "&frames=1&lidar=0");
  EXPECT_FALSE(images.info().has_scans);
  EXPECT_EQ(images.info().points_per_scan, 0u);
  EXPECT_FALSE(images.frame(0).hasScan());
  EXPECT_EQ(errorOf([] { open("sim:street?camera=0&lidar=0"); }).where(), "camera");
}

/// The street's lidar reports what KITTI's HDL-64E does per class (docs/sim.md): road and
/// pavement about 0.3, cars 0 in a large share of their points, walls rarely 0.
/// Intensity per class of the points within 25 m of a street's first two frames.
std::map<std::string, std::vector<float>> intensityByClass(const std::string& uri) {
  const SimStreetSource street = open(uri);
  std::map<std::string, std::vector<float>> by_class;
  for (std::size_t f = 0; f < street.size(); ++f) {
    const Frame frame = street.frame(f);
    for (Eigen::Index i = 0; i < frame.points_lidar.rows(); ++i) {
      if (frame.points_lidar.row(i).head<3>().norm() > 25.0f) continue;
      by_class[ClassSet::defaultSet().info(frame.point_labels[static_cast<std::size_t>(i)]).name].push_back(
          frame.points_lidar(i, 3));
    }
  }
  return by_class;
}

double zeroShareOf(const std::vector<float>& v) {
  return static_cast<double>(std::count(v.begin(), v.end(), 0.0f)) / static_cast<double>(v.size());
}

TEST(SimStreet, IntensityPerClassResemblesKitti) {
  auto by_class = intensityByClass(kFast + "&frames=2&camera=0&seed=5");
  auto zeroShare = [&](const std::string& c) { return zeroShareOf(by_class.at(c)); };
  auto medianOfReturns = [&](const std::string& c) {
    std::vector<float> v;
    for (float x : by_class.at(c))
      if (x > 0.0f) v.push_back(x);
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  for (const char* c : {"tarmac", "vehicle"}) ASSERT_GT(by_class[c].size(), 500u) << c;
  EXPECT_NEAR(medianOfReturns("tarmac"), 0.27, 0.05);  // KITTI: 0.26-0.28 within 25 m
  EXPECT_LT(zeroShare("tarmac"), 0.12);                // KITTI: 9-10 %
  EXPECT_GT(zeroShare("vehicle"), 0.2);                // KITTI: 23-51 %
  EXPECT_LT(zeroShare("vehicle"), 0.6);
  // Another sensor: no specular or weak returns read 0 (only the intensity noise's clamp can).
  auto matte = intensityByClass(kFast + "&frames=2&camera=0&seed=5&specular=0&weak_return_energy=0");
  EXPECT_LT(zeroShareOf(matte.at("vehicle")), 0.05);  // dark glass and tyres near 0 can clamp
  EXPECT_EQ(zeroShareOf(matte.at("tarmac")), 0.0);
}

TEST(SimStreet, UriErrorsNameTheKey) {
  struct Case {
    const char* uri;
    const char* key;
  };
  for (const Case& c : {Case{"sim:street?colour=red", "colour"}, Case{"sim:street?frames=abc", "frames"},
                        Case{"sim:street?frames=0", "frames"}, Case{"sim:street?speed_mps=fast", "speed_mps"},
                        Case{"sim:street?beams=0", "beams"}, Case{"sim:street?noise=-1", "noise"},
                        Case{"sim:street?calib=wrong", "calib"}, Case{"sim:street?origin=1,2", "origin"},
                        Case{"sim:street?seed=1&seed=2", "seed"}, Case{"sim:street?width=10", "width"},
                        Case{"sim:street?length_m=1e400", "length_m"},
                        Case{"sim:street?intensity_incidence=-0.1", "intensity_incidence"},
                        Case{"sim:street?weak_return_energy=2", "weak_return_energy"},
                        Case{"sim:street?specular=maybe", "specular"}}) {
    const Error e = errorOf([&] { SimStreetParams::fromUri(c.uri); });
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << c.uri;
    EXPECT_EQ(e.where(), c.key) << c.uri << ": " << e.what();
  }
  EXPECT_EQ(errorOf([] { SimStreetParams::fromUri("sim:target?seed=1"); }).kind(), ErrorKind::kUnsupported);
  const SimStreetParams p = SimStreetParams::fromUri("sim:street?frames=3&seed=9&origin=48.1,11.5,520&fx=500");
  EXPECT_EQ(p.frames, 3u);
  EXPECT_EQ(p.seed, 9u);
  EXPECT_DOUBLE_EQ(p.origin.lat_deg, 48.1);
  EXPECT_DOUBLE_EQ(*p.fx_px, 500.0);
}

}  // namespace
}  // namespace semmap

#include "drivers/kitti_odometry.hpp"

#include <gtest/gtest.h>

#include <map>

#include "drivers/dataset_files.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/kitti_raw.hpp"
#include "drivers/kitti_scan.hpp"
#include "drivers/oxts.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

ClassId id(const char* name) { return ClassSet::defaultSet().find(name).value(); }

TEST(KittiOdometry, TinySequence) {
  const auto source = openKittiOdometry(test::fixture("semantic-kitti"), {});
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "semantic-kitti");
  ASSERT_EQ(info.frames, 2u);
  EXPECT_TRUE(info.has_scans && info.has_point_labels && info.has_poses);
  EXPECT_FALSE(info.has_images);
  EXPECT_EQ(info.pose_source, "poses.txt");
  EXPECT_FALSE(info.geo_origin);

  const fs::path seq = test::fixture("semantic-kitti/sequences/00");
  const Frame f0 = source->frame(0), f1 = source->frame(1);
  ASSERT_EQ(f0.point_labels.size(), static_cast<std::size_t>(f0.points_lidar.rows()));
  EXPECT_TRUE(f1.point_labels.empty());  // frame 1 has no label file
  const auto raw = readSemanticKittiLabels(seq / "labels/000000.label", f0.point_labels.size());
  std::size_t labelled = 0;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    EXPECT_EQ(f0.point_labels[i], semanticKittiClass(raw[i] & 0xFFFFu));
    labelled += f0.point_labels[i].isIgnored() ? 0 : 1;
  }
  EXPECT_GT(labelled, raw.size() / 2);
  EXPECT_NEAR(static_cast<double>(f1.stamp_ns) * 1e-9, parseNumbers(readTextLines(seq / "times.txt")[1], "t")[0], 1e-9);

  // Lidar pose = inv(Tr) · P · Tr.
  const Eigen::Isometry3d Tr = KittiCalibFile::read(seq / "calib.txt").rigid3x4("Tr");
  const auto camera_poses = readOdometryPoses(seq / "poses.txt");
  ASSERT_TRUE(f1.pose);
  EXPECT_TRUE(f1.pose->T_world_lidar.isApprox(Tr.inverse() * camera_poses[1] * Tr, 1e-12));
  // (KITTI prints Tr with 10 digits: its inverse-by-transpose is exact only to ~1e-9.)
  EXPECT_TRUE((lidarPoseFromCameraPose(camera_poses[1], Tr) * Tr.inverse()).isApprox(Tr.inverse() * camera_poses[1], 1e-6));
}

TEST(KittiOdometry, CameraFoldsP2TranslationIntoTheExtrinsic) {
  const fs::path seq = test::fixture("semantic-kitti/sequences/00");
  const Frame f = openKittiOdometry(seq, {})->frame(0);
  const KittiCalibFile calib = KittiCalibFile::read(seq / "calib.txt");
  const Eigen::Matrix<double, 3, 4> P2 = calib.matrix3x4("P2");
  Eigen::Matrix4d Tr = Eigen::Matrix4d::Identity();
  Tr.topRows<3>() = calib.matrix3x4("Tr");
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); ++i) {
    const Eigen::Vector3d X = f.points_lidar.row(i).head<3>().cast<double>().transpose();
    const Eigen::Vector3d ours = f.camera.K * (f.T_camera_lidar * X);
    const Eigen::Vector3d devkit = P2 * Tr * X.homogeneous();
    EXPECT_LT((ours - devkit).norm(), 1e-9 * (1.0 + devkit.norm()));
  }
}

TEST(KittiOdometry, MalformedSequences) {
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-label-count");
    const fs::path label = root / "sequences/00/labels/000000.label";
    test::truncateTo(label, fs::file_size(label) - 8);
    const auto source = openKittiOdometry(root, {});
    expectError([&] { source->frame(0); }, ErrorKind::kCorrupt, "but its scan has");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-unknown-id");
    const fs::path label = root / "sequences/00/labels/000000.label";
    auto bytes = test::readBytes(label);
    bytes[4 * 7] = 0x39;  // point 7: semantic id 0x..39 = 57 (with its high byte 0), not in the list
    bytes[4 * 7 + 1] = 0x00;
    test::writeBytes(label, bytes);
    expectError([&] { openKittiOdometry(root, {})->frame(0); }, ErrorKind::kCorrupt, "point 7 has semantic id 57");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-stray-label");
    fs::copy_file(root / "sequences/00/labels/000000.label", root / "sequences/00/labels/000007.label");
    expectError([&] { openKittiOdometry(root, {}); }, ErrorKind::kCorrupt, "000007.label");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-short-poses");
    test::writeText(root / "sequences/00/poses.txt", readTextLines(root / "sequences/00/poses.txt")[0] + "\n");
    expectError([&] { openKittiOdometry(root, {}); }, ErrorKind::kCorrupt, "has 1 lines but the sequence has frame 000001");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-bad-pose");
    test::writeText(root / "sequences/00/poses.txt", "1 0 0 0 0 1 0 0 0 0 1\n1 0 0 0 0 1 0 0 0 0 1 0\n");
    expectError([&] { openKittiOdometry(root, {}); }, ErrorKind::kCorrupt, "poses.txt:1");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-no-tr");
    std::string text;
    for (const auto& l : readTextLines(root / "sequences/00/calib.txt"))
      if (l.rfind("Tr:", 0) != 0) text += l + "\n";
    test::writeText(root / "sequences/00/calib.txt", text);
    expectError([&] { openKittiOdometry(root, {}); }, ErrorKind::kCorrupt, "missing calibration key 'Tr'");
  }
  {
    const fs::path root = test::copyFixture("semantic-kitti", "odo-bad-selection");
    OpenOptions options;
    options.sequences = {"07"};
    expectError([&] { openKittiOdometry(root, options); }, ErrorKind::kNotFound, "has no sequence '07' (it holds 00)");
  }
}

TEST(KittiOdometry, RootWithSeveralSequencesOpensThemAll) {
  const fs::path root = test::copyFixture("semantic-kitti", "odo-two-seqs");
  fs::copy(root / "sequences/00", root / "sequences/01", fs::copy_options::recursive);
  // Sequence 01 gets another calibration: each frame keeps its own sequence's.
  std::string calib;
  for (const auto& l : readTextLines(root / "sequences/01/calib.txt"))
    calib += (l.rfind("P2:", 0) == 0 ? "P2: 700 0 600 45 0 700 180 0.2 0 0 1 0.003" : l) + "\n";
  test::writeText(root / "sequences/01/calib.txt", calib);

  const auto both = openKittiOdometry(root, {});
  const SourceInfo& info = both->info();
  EXPECT_EQ(info.format, "semantic-kitti");
  ASSERT_EQ(both->size(), 4u);
  EXPECT_EQ(info.places, (std::vector<std::string>{"00", "01"}));
  EXPECT_FALSE(info.has_poses);  // each sequence has its own world frame
  EXPECT_TRUE(info.has_point_labels);
  const Frame a = both->frame(1), b = both->frame(2);
  EXPECT_EQ(a.id, "00/000001");
  EXPECT_EQ(b.id, "01/000000");
  EXPECT_EQ(both->place(1), "00");
  EXPECT_EQ(both->place(3), "01");
  EXPECT_FALSE(b.pose);
  EXPECT_FALSE(both->pose(0));
  EXPECT_DOUBLE_EQ(b.camera.K(0, 0), 700.0);
  EXPECT_NE(a.camera.K(0, 0), 700.0);
  const Frame alone = openKittiOdometry(root / "sequences/01", {})->frame(0);
  EXPECT_EQ(alone.points_lidar, b.points_lidar);
  EXPECT_EQ(alone.point_labels, b.point_labels);
  EXPECT_TRUE(alone.pose);  // one sequence keeps its poses

  OpenOptions select;
  select.sequences = {"01"};
  const auto one = openKittiOdometry(root, select);
  EXPECT_EQ(one->size(), 2u);
  EXPECT_TRUE(one->info().has_poses);
  EXPECT_EQ(one->frame(0).points_lidar, b.points_lidar);
  select.sequences = {"01", "00"};
  EXPECT_EQ(openKittiOdometry(root, select)->frame(0).id, "00/000000");  // sequence order, not the list's

  OpenOptions georeferenced;
  georeferenced.oxts_dir = (root / "oxts").string();
  expectError([&] { openKittiOdometry(root, georeferenced); }, ErrorKind::kUnsupported, "--oxts georeferences one");
  expectError([&] { both->frame(4); }, ErrorKind::kNotFound, "");
}

TEST(KittiOdometry, RealFrame0LabelCountsMatchSourceMd) {
  SEMMAP_SHARED_OR_SKIP(seq, "semantic-kitti/sequences/00");
  const PointMatrix points = readVelodyneScan(seq + "/velodyne/000000.bin");
  ASSERT_EQ(points.rows(), 124668);  // SOURCE.md
  std::map<std::uint32_t, std::size_t> counts;
  for (const std::uint32_t label : readSemanticKittiLabels(seq + "/labels/000000.label", 124668)) ++counts[label & 0xFFFFu];
  // "Label ids present in frame 000000 (points)" of SOURCE.md.
  const std::map<std::uint32_t, std::size_t> expected = {
      {0, 2184},   {1, 4},      {10, 4234},  {40, 34228}, {44, 3268},  {48, 26360}, {50, 18268}, {51, 370}, {52, 1471},
      {60, 1053},  {70, 27123}, {71, 1192},  {72, 2964},  {80, 532},   {81, 102},   {99, 1227},  {255, 88}};
  EXPECT_EQ(counts, expected);

  const Frame f = openKittiOdometry(seq, {})->frame(0);
  std::map<ClassId, std::size_t> ours;
  for (const ClassId c : f.point_labels) ++ours[c];
  EXPECT_EQ(ours[id("tarmac")], 34228u + 3268u + 1053u);
  EXPECT_EQ(ours[id("pavement")], 26360u);
  EXPECT_EQ(ours[id("wall")], 18268u + 1471u);
  EXPECT_EQ(ours[id("foliage")], 27123u + 1192u);
  EXPECT_EQ(ours[id("grass")], 2964u);
  EXPECT_EQ(ours[id("vehicle")], 4234u);
  EXPECT_EQ(ours[kIgnored], 2184u + 4u + 370u + 532u + 102u + 1227u + 88u);
}

TEST(KittiOdometry, RealRootOpensEverySequence) {
  SEMMAP_SHARED_OR_SKIP(root, "semantic-kitti");
  const auto source = openKittiOdometry(root, {});
  const SourceInfo& info = source->info();
  // SOURCE.md: sequence 00 frames 0-9 and frames 0, 3, 6, 9 of eight more sequences, every one
  // labelled and with its image.
  EXPECT_EQ(info.places, (std::vector<std::string>{"00", "01", "02", "03", "04", "05", "06", "09", "10"}));
  ASSERT_EQ(source->size(), 10u + 8u * 4u);
  EXPECT_TRUE(info.has_point_labels && info.has_images && info.has_scans);
  std::map<std::string, std::size_t> per_place;
  for (std::size_t i = 0; i < source->size(); ++i) ++per_place[source->place(i)];
  EXPECT_EQ(per_place["00"], 10u);
  EXPECT_EQ(per_place["10"], 4u);
  const Frame last = source->frame(source->size() - 1);
  EXPECT_EQ(last.id, "10/000009");
  EXPECT_EQ(last.point_labels.size(), static_cast<std::size_t>(last.points_lidar.rows()));
  EXPECT_EQ(last.camera.width, last.image_bgr.cols);

  const auto seq00 = openKittiOdometry(fs::path(root) / "sequences/00", {});
  ASSERT_EQ(seq00->size(), 10u);
  for (std::size_t i = 0; i < seq00->size(); ++i) EXPECT_FALSE(seq00->frame(i).point_labels.empty()) << i;
  EXPECT_TRUE(seq00->pose(0)->T_world_lidar.isApprox(Eigen::Isometry3d::Identity(), 1e-6));
}

TEST(KittiOdometry, GeoreferencedWithTheRawDriveOxts) {
  SEMMAP_SHARED_OR_SKIP(root, "semantic-kitti/sequences/00");
  SEMMAP_SHARED_OR_SKIP(oxts, "kitti-raw/2011_10_03/2011_10_03_drive_0027_sync/oxts");
  SEMMAP_SHARED_OR_SKIP(day0926, "kitti-raw/2011_09_26");
  OpenOptions options;
  options.oxts_dir = oxts;
  // 2011_10_03 ships no calib_imu_to_velo.txt; its IMU→Velodyne equals 2011_09_26's (SOURCE.md).
  expectError([&] { openKittiOdometry(root, options); }, ErrorKind::kNotFound, "calib_imu_to_velo.txt");
  options.calib_dir = day0926;
  const auto geo = openKittiOdometry(root, options);
  const auto local = openKittiOdometry(root, {});
  EXPECT_EQ(geo->info().pose_source, "poses.txt+oxts");
  ASSERT_TRUE(geo->info().geo_origin);
  ASSERT_EQ(geo->size(), local->size());
  // One rigid move: relative poses are the odometry's, to numerical precision.
  for (std::size_t i = 1; i < geo->size(); ++i) {
    const Eigen::Isometry3d rel_geo = geo->pose(i - 1)->T_world_lidar.inverse() * geo->pose(i)->T_world_lidar;
    const Eigen::Isometry3d rel_local = local->pose(i - 1)->T_world_lidar.inverse() * local->pose(i)->T_world_lidar;
    EXPECT_TRUE(rel_geo.isApprox(rel_local, 1e-6)) << "step " << i;
  }
  // And the moved trajectory lies on the GPS/INS track, heading the same way.
  const Eigen::Isometry3d T_velo_imu = readKittiImuToVelo(fs::path(day0926) / "calib_imu_to_velo.txt");
  std::vector<std::size_t> numbers(geo->size());
  for (std::size_t i = 0; i < numbers.size(); ++i) numbers[i] = i;
  const auto gps = readOxtsPoses(oxts, numbers, std::nullopt, T_velo_imu);
  double squared_sum = 0.0;
  for (std::size_t i = 0; i < geo->size(); ++i) {
    const double offset_m = (geo->pose(i)->T_world_lidar.translation() - gps[i].T_world_lidar.translation()).norm();
    // The OXTS records of the first frames are interpolated (drivers/kitti_odometry.hpp): the
    // rigid fit leaves them furthest from the odometry, ~0.5 m at frame 0 of ten.
    EXPECT_LT(offset_m, 0.6) << "frame " << i;
    squared_sum += offset_m * offset_m;
    const Eigen::Vector3d heading_geo = geo->pose(i)->T_world_lidar.linear().col(0);
    const Eigen::Vector3d heading_gps = gps[i].T_world_lidar.linear().col(0);
    EXPECT_GT(heading_geo.dot(heading_gps), std::cos(2.0 * M_PI / 180.0)) << "frame " << i;
  }
  EXPECT_LT(std::sqrt(squared_sum / static_cast<double>(geo->size())), 0.3);
}

TEST(KittiOdometry, GeoreferenceRecoversAKnownMove) {
  // Odometry poses along a curve, and "GPS" poses = a known rigid move of them.
  const Eigen::Isometry3d T_world_odom =
      Eigen::Translation3d(412.5, -87.25, 3.0) * Eigen::AngleAxisd(2.2, Eigen::Vector3d(0.05, -0.02, 1.0).normalized());
  std::vector<Eigen::Isometry3d> odometry, gps;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Isometry3d T = Eigen::Translation3d(0.8 * i, 0.05 * i * i, 0.0) * Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitZ());
    odometry.push_back(T);
    gps.push_back(T_world_odom * T);
  }
  const OdometryGeoreference geo = georeferenceOdometry(odometry, gps);
  EXPECT_TRUE(geo.T_world_odom.isApprox(T_world_odom, 1e-9));
  EXPECT_LT(geo.rms_residual_m, 1e-9);
}

}  // namespace
}  // namespace semmap

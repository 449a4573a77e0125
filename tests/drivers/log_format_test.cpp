#include "drivers/log_format.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <fstream>
#include <thread>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"
#include "tests/drivers/frame_equality.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

fs::path record(const FrameSource& source, const std::string& tag, LogImageCodec codec = LogImageCodec::kPng) {
  const fs::path log = fs::path(test::tempDir(tag)) / "rec.semlog";
  LogWriter writer(log, source.info(), codec);
  for (std::size_t i = 0; i < source.size(); ++i) writer.append(source.frame(i));
  writer.close();
  return log;
}

void expectReplayIdentical(const std::string& fixture_path, const std::string& tag,
                           LogImageCodec codec = LogImageCodec::kPng) {
  const auto source = openSource(test::fixture(fixture_path));
  const fs::path log = record(*source, tag, codec);
  const auto replay = openSemmapLog(log);
  EXPECT_EQ(replay->info().format, "semmap-log");
  EXPECT_EQ(replay->info().recorded_format, source->info().format);
  ASSERT_EQ(replay->size(), source->size());
  EXPECT_EQ(replay->info().has_images, source->info().has_images);
  EXPECT_EQ(replay->info().has_point_labels, source->info().has_point_labels);
  EXPECT_EQ(replay->info().has_poses, source->info().has_poses);
  EXPECT_EQ(replay->info().image_width, source->info().image_width);
  EXPECT_EQ(replay->info().points_per_scan, source->info().points_per_scan);
  for (std::size_t i = 0; i < source->size(); ++i) {
    test::expectFramesIdentical(source->frame(i), replay->frame(i));
    const auto pose = replay->pose(i);  // read without decoding the bulk data
    ASSERT_EQ(pose.has_value(), source->pose(i).has_value());
    if (pose) {
      EXPECT_TRUE(pose->T_world_lidar.matrix() == source->pose(i)->T_world_lidar.matrix());
    }
  }
}

TEST(LogFormat, ReplayIsBitExactForEveryFormat) {
  expectReplayIdentical("kitti-raw/2011_09_26/2011_09_26_drive_0052_sync", "log-raw");  // images, scans, oxts poses
  expectReplayIdentical("semantic-kitti", "log-semantic");                             // point labels, local poses
  expectReplayIdentical("kitti-object", "log-object");                                 // vehicle labels
  expectReplayIdentical("label-images", "log-labels");                                 // pixel labels
  expectReplayIdentical("pointcloud", "log-pointcloud");
}

TEST(LogFormat, RawImageLogsReplayBitExactAndSayWhatTheyAre) {
  expectReplayIdentical("kitti-raw/2011_09_26/2011_09_26_drive_0052_sync", "log-raw-raw", LogImageCodec::kRaw);
  expectReplayIdentical("label-images", "log-labels-raw", LogImageCodec::kRaw);  // CV_8UC1 pixel labels
  const auto source = openSource(test::fixture("label-images"));
  const fs::path png = record(*source, "log-codec-png"), raw = record(*source, "log-codec-raw", LogImageCodec::kRaw);
  const auto header = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::array<std::uint32_t, 4> h{};
    in.seekg(8);
    in.read(reinterpret_cast<char*>(h.data()), sizeof h);
    return h;  // version, header size, flags, reserved
  };
  EXPECT_EQ(header(png)[0], 1u);  // PNG logs stay version 1: older builds read them
  EXPECT_EQ(header(png)[2], 0u);
  EXPECT_EQ(header(raw)[0], 2u);
  EXPECT_EQ(header(raw)[2], 1u);
  // A raw log whose flag is cleared reads its images as PNG: a clear error, not garbage.
  {
    std::fstream f(raw, std::ios::binary | std::ios::in | std::ios::out);
    const std::uint32_t zero = 0;
    f.seekp(16);
    f.write(reinterpret_cast<const char*>(&zero), 4);
  }
  expectError([&] { openSemmapLog(raw); }, ErrorKind::kCorrupt, "PNG");
  // Unknown flags, or flags on a version 1 log, are refused.
  {
    std::fstream f(png, std::ios::binary | std::ios::in | std::ios::out);
    const std::uint32_t one = 1;
    f.seekp(16);
    f.write(reinterpret_cast<const char*>(&one), 4);
  }
  expectError([&] { openSemmapLog(png); }, ErrorKind::kUnsupported, "flags");
}

TEST(LogFormat, SyntheticFrameWithEveryFieldSet) {
  Frame f;
  f.stamp_ns = -123456789012345;
  f.id = "sim:street#3 \xc3\xa9";
  f.image_bgr = cv::Mat(5, 7, CV_8UC3);
  cv::randu(f.image_bgr, 0, 256);
  f.points_lidar = PointMatrix::Random(11, 4);
  f.camera.K << 500.25, 0.5, 3.5, 0, 499.75, 2.5, 0, 0, 1;
  f.camera.distortion << 0.1, -0.2, 0.001, -0.002, 0.03;
  f.camera.width = 7;
  f.camera.height = 5;
  f.T_camera_lidar = Eigen::Translation3d(0.1, -0.2, 0.3) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized());
  Pose pose;
  pose.T_world_lidar = Eigen::Translation3d(1e5 + 0.123456789, -2e4, 3.5) * Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitZ());
  pose.covariance = Eigen::Matrix<double, 6, 6>::Random();
  pose.source = "sim-gps-ins";
  pose.enu_origin = GeoPoint{49.0143239, 8.3527312, 110.2377};
  f.pose = pose;
  for (int i = 0; i < 11; ++i) f.point_labels.emplace_back(static_cast<std::uint8_t>(i == 3 ? 255 : i));
  f.pixel_labels = cv::Mat(5, 7, CV_8UC1);
  cv::randu(f.pixel_labels, 0, 256);

  SourceInfo info;
  info.format = "sim";
  info.true_T_camera_lidar = f.T_camera_lidar;
  const fs::path log = fs::path(test::tempDir("log-synthetic")) / "s.semlog";
  {
    LogWriter writer(log, info);
    writer.append(f);
    writer.append(Frame{});  // an empty frame is a valid frame
    writer.close();
  }
  const auto replay = openSemmapLog(log);
  ASSERT_EQ(replay->size(), 2u);
  test::expectFramesIdentical(f, replay->frame(0));
  test::expectFramesIdentical(Frame{}, replay->frame(1));
  ASSERT_TRUE(replay->info().true_T_camera_lidar);
  EXPECT_TRUE(replay->info().true_T_camera_lidar->matrix() == f.T_camera_lidar.matrix());
}

TEST(LogFormat, WriterRefusesFramesItCannotReplay) {
  const fs::path log = fs::path(test::tempDir("log-refuse")) / "r.semlog";
  LogWriter writer(log, SourceInfo{});
  Frame grey;
  grey.image_bgr = cv::Mat(4, 4, CV_8UC1, cv::Scalar(1));
  expectError([&] { writer.append(grey); }, ErrorKind::kInvalidArgument, "image_bgr");
  Frame labels;
  labels.points_lidar = PointMatrix::Zero(3, 4);
  labels.point_labels = {kIgnored};
  expectError([&] { writer.append(labels); }, ErrorKind::kInvalidArgument, "point_labels");
  Frame nan;
  nan.points_lidar = PointMatrix::Zero(2, 4);
  nan.points_lidar(1, 1) = std::numeric_limits<float>::quiet_NaN();
  expectError([&] { writer.append(nan); }, ErrorKind::kInvalidArgument, "NaN");
}

TEST(LogFormat, UnfinishedRecordingLeavesNoLog) {
  const fs::path dir = test::tempDir("log-unfinished");
  {
    LogWriter writer(dir / "u.semlog", SourceInfo{});
    writer.append(Frame{});
    EXPECT_FALSE(fs::exists(dir / "u.semlog"));
  }  // destroyed without close(): as after an exception
  EXPECT_FALSE(fs::exists(dir / "u.semlog"));
  EXPECT_FALSE(fs::exists(dir / "u.semlog.partial"));
}

TEST(LogFormat, CorruptLogsAreDetected) {
  const auto source = openSource(test::fixture("kitti-raw/2011_09_26/2011_09_26_drive_0052_sync"));
  const fs::path good = record(*source, "log-corrupt");
  const auto bytes = test::readBytes(good);
  const fs::path dir = good.parent_path();
  const auto variant = [&](const std::string& name, std::vector<std::uint8_t> b) {
    test::writeBytes(dir / name, b);
    return dir / name;
  };
  // Truncated anywhere: in the header, mid-record, just before the END record.
  for (const std::size_t keep : {std::size_t{10}, std::size_t{30}, bytes.size() / 2, bytes.size() - 20, bytes.size() - 1}) {
    const fs::path p = variant("cut.semlog", std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<long>(keep)));
    expectError([&] { openSemmapLog(p); }, ErrorKind::kCorrupt, "cut.semlog");
  }
  // Oversized: bytes after the END record.
  {
    auto b = bytes;
    b.insert(b.end(), 64, 0x55);
    const fs::path p = variant("long.semlog", b);
    expectError([&] { openSemmapLog(p); }, ErrorKind::kCorrupt, "record");
  }
  // The END record's tag zeroed and its size made impossible: the message names
  // the tag's bytes and the size instead of ending at the first NUL.
  {
    auto b = bytes;
    const std::string end_tag = "END ";
    const auto at = std::find_end(b.begin(), b.end(), end_tag.begin(), end_tag.end());
    ASSERT_NE(at, b.end());
    std::fill(at, at + 12, std::uint8_t{0});  // tag and size
    at[11] = 0x7f;                              // size 0x7f00000000000000
    const fs::path p = variant("zero-tag.semlog", b);
    expectError([&] { openSemmapLog(p); }, ErrorKind::kCorrupt, "'\\x00\\x00\\x00\\x00'");
  }
  // A flipped byte inside frame 1's payload: CRC error when (and only when) that frame is read.
  {
    auto b = bytes;
    b[bytes.size() - 200] ^= 0x40;
    const fs::path p = variant("flip.semlog", b);
    const auto log = openSemmapLog(p);
    EXPECT_NO_THROW(log->frame(0));
    expectError([&] { log->frame(1); }, ErrorKind::kCorrupt, "CRC mismatch");
  }
  // Another version, bad magic, garbage.
  {
    auto b = bytes;
    b[8] = 9;
    const fs::path p = variant("v9.semlog", b);
    expectError([&] { openSemmapLog(p); }, ErrorKind::kUnsupported, "version 9");
  }
  {
    auto b = bytes;
    b[0] = 'X';
    const fs::path p = variant("magic.semlog", b);
    EXPECT_FALSE(isSemmapLog(p));
    expectError([&] { openSemmapLog(p); }, ErrorKind::kCorrupt, "bad magic");
  }
  {
    const fs::path p = variant("garbage.semlog", test::garbageBytes(5000));
    expectError([&] { openSemmapLog(p); }, ErrorKind::kCorrupt, "garbage.semlog");
  }
  expectError([&] { openSemmapLog(dir / "none.semlog"); }, ErrorKind::kNotFound, "none.semlog");
}

TEST(LogFormat, PngHeadersAnnouncingMoreThanTheirBytesHoldAreRefusedBeforeDecoding) {
  // Made for tests/fuzz/fuzz_semmap_log, which reports it as out-of-memory: a 2.5 KB log whose
  // first frame's PNG announces 30000 x 30000 pixels made OpenCV allocate 2.7 GB before decoding
  // failed. Its records' CRCs are valid: only the PNG header lies.
  const std::string bomb = test::sourceDir() + "/tests/fuzz/regressions/semmap_log/png_30000x30000.semlog";
  expectError([&] { openSemmapLog(bomb); }, ErrorKind::kCorrupt, "image: PNG header announces 30000 x 30000 pixels");
}

TEST(LogFormat, ConcurrentReadsAgree) {
  const auto source = openSource(test::fixture("semantic-kitti"));
  const auto log = openSemmapLog(record(*source, "log-threads"));
  std::vector<Frame> frames(8);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < frames.size(); ++t) threads.emplace_back([&, t] { frames[t] = log->frame(t % log->size()); });
  for (auto& t : threads) t.join();
  for (std::size_t t = 0; t < frames.size(); ++t) test::expectFramesIdentical(frames[t], source->frame(t % log->size()));
}

}  // namespace
}  // namespace semmap

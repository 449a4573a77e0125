#include "api/frame_codec.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "api/base64.hpp"
#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

using nlohmann::json;

FrameDecodeContext context() {
  FrameDecodeContext c;
  c.to_enu = [](const GeoPoint& p) {
    return Eigen::Vector3d((p.lon_deg - 10.0) * 1e5, (p.lat_deg - 50.0) * 1e5, p.alt_m - 100.0);
  };
  c.map_origin = GeoPoint{50.0, 10.0, 100.0};
  return c;
}

std::string scanBytes(const std::vector<std::array<float, 4>>& points) {
  std::string bytes(points.size() * 16, '\0');
  std::memcpy(bytes.data(), points.data(), bytes.size());
  return bytes;
}

std::string pngBytes(int width, int height) {
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(10, 20, 30));
  img.at<cv::Vec3b>(1, 2) = cv::Vec3b(200, 100, 50);
  std::vector<std::uint8_t> out;
  cv::imencode(".png", img, out);
  return std::string(out.begin(), out.end());
}

json identity16() { return json::array({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}); }

/// A valid frame: 3 points, an 8x6 PNG, a camera and a pose.
json validFrame() {
  return json{{"stamp_ns", 1234567890123LL},
              {"id", "robot-1/000001"},
              {"camera", {{"K", {5, 0, 4, 0, 5, 3, 0, 0, 1}}, {"width", 8}, {"height", 6}}},
              {"T_camera_lidar", identity16()},
              {"pose", {{"T_world_lidar", json::array({1, 0, 0, 10, 0, 1, 0, 20, 0, 0, 1, 1, 0, 0, 0, 1})}}},
              {"image", {{"encoding", "png"}, {"data", base64Encode(pngBytes(8, 6))}}},
              {"scan", {{"encoding", "xyzi_f32le"}, {"points", 3}, {"data", base64Encode(scanBytes({{1, 2, 3, 0.5f}, {4, 5, 6, 0}, {-7, 8, -9, 1}}))}}}};
}

/// Expects decoding to fail naming `field`.
void expectRejected(const json& body, const std::string& field) {
  try {
    (void)decodeFrameJson(body.dump(), context());
    ADD_FAILURE() << "accepted a frame with a bad " << field;
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), field) << e.what();
  }
}

TEST(DecodeFrameJson, DecodesEveryPart) {
  const Frame f = decodeFrameJson(validFrame().dump(), context());
  EXPECT_EQ(f.stamp_ns, 1234567890123LL);
  EXPECT_EQ(f.id, "robot-1/000001");
  ASSERT_EQ(f.points_lidar.rows(), 3);
  EXPECT_FLOAT_EQ(f.points_lidar(2, 0), -7.0f);
  EXPECT_FLOAT_EQ(f.points_lidar(0, 3), 0.5f);
  ASSERT_EQ(f.image_bgr.cols, 8);
  EXPECT_EQ(f.image_bgr.at<cv::Vec3b>(1, 2), cv::Vec3b(200, 100, 50));
  EXPECT_DOUBLE_EQ(f.camera.K(0, 2), 4.0);
  ASSERT_TRUE(f.pose);
  EXPECT_TRUE(f.pose->T_world_lidar.translation().isApprox(Eigen::Vector3d(10, 20, 1)));
  EXPECT_EQ(f.pose->source, "http");
  EXPECT_DOUBLE_EQ(f.pose->enu_origin->lat_deg, 50.0);
}

TEST(DecodeFrameJson, AcceptsAWgs84Pose) {
  json body = validFrame();
  body["pose"] = {{"position_wgs84", {50.0002, 10.0001, 101.5}}, {"orientation_enu_xyzw", {0, 0, 0.7071068, 0.7071068}}};
  const Frame f = decodeFrameJson(body.dump(), context());
  EXPECT_TRUE(f.pose->T_world_lidar.translation().isApprox(Eigen::Vector3d(10, 20, 1.5), 1e-6));
  EXPECT_TRUE((f.pose->T_world_lidar.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-6));
}

TEST(DecodeFrameJson, AcceptsScanOnlyFramesAndRawBgr) {
  json body = validFrame();
  body.erase("image");
  body.erase("camera");
  EXPECT_TRUE(decodeFrameJson(body.dump(), context()).image_bgr.empty());
  body = validFrame();
  body["image"] = {{"encoding", "bgr8"}, {"width", 8}, {"height", 6}, {"data", base64Encode(std::string(8 * 6 * 3, '\x7f'))}};
  EXPECT_EQ(decodeFrameJson(body.dump(), context()).image_bgr.at<cv::Vec3b>(5, 7), cv::Vec3b(127, 127, 127));
}

TEST(DecodeFrameJson, NamesTheFieldAtFault) {
  json b = validFrame();
  b.erase("pose");
  expectRejected(b, "pose");
  b = validFrame();
  b["pose"]["T_world_lidar"][0] = 2;  // scaled: not rigid
  expectRejected(b, "pose.T_world_lidar");
  b = validFrame();
  b["stamp_ns"] = -5;
  expectRejected(b, "stamp_ns");
  b = validFrame();
  b["stamp_ns"] = 1.5;
  expectRejected(b, "stamp_ns");
  b = validFrame();
  b["scan"]["data"] = "not base64!";
  expectRejected(b, "scan.data");
  b = validFrame();
  b["scan"]["data"] = base64Encode(scanBytes({{1, 2, std::nanf(""), 0}}));
  b["scan"]["points"] = 1;
  expectRejected(b, "scan.data");
  b = validFrame();
  b["scan"]["data"] = base64Encode(scanBytes({{1, 2, 3, 7.0f}}));
  b["scan"]["points"] = 1;
  expectRejected(b, "scan.data");
  b = validFrame();
  b["scan"]["points"] = 4;
  expectRejected(b, "scan.points");
  b = validFrame();
  b.erase("scan");
  expectRejected(b, "scan");
  b = validFrame();
  b["camera"]["width"] = 9;
  expectRejected(b, "camera");
  b = validFrame();
  b["camera"]["K"][0] = -5;
  expectRejected(b, "camera");
  b = validFrame();
  b["image"]["encoding"] = "jpeg";  // the data is PNG
  expectRejected(b, "image.encoding");
  b = validFrame();
  b["image"]["data"] = base64Encode("\x89PNG\r\n\x1a\nnot really");
  expectRejected(b, "image.data");
  b = validFrame();
  b["id"] = std::string(200, 'x');
  expectRejected(b, "id");
  b = validFrame();
  b["pose"]["position_wgs84"] = {50, 10, 100};
  expectRejected(b, "pose.position_wgs84");
}

TEST(DecodeFrameJson, RefusesMalformedAndDeeplyNestedJson) {
  try {
    (void)decodeFrameJson("{\"stamp_ns\": 1,", context());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt);
  }
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  try {
    (void)decodeFrameJson(deep, context());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nested"), std::string::npos);
  }
}

TEST(ProbeImageSize, ReadsPngAndJpegHeaders) {
  const auto png = probeImageSize(pngBytes(8, 6));
  ASSERT_TRUE(png);
  EXPECT_EQ(png->width, 8);
  EXPECT_EQ(png->height, 6);
  EXPECT_EQ(png->format, "png");
  std::vector<std::uint8_t> jpeg;
  cv::imencode(".jpg", cv::Mat(7, 13, CV_8UC3, cv::Scalar(1, 2, 3)), jpeg);
  const auto j = probeImageSize(std::string(jpeg.begin(), jpeg.end()));
  ASSERT_TRUE(j);
  EXPECT_EQ(j->width, 13);
  EXPECT_EQ(j->height, 7);
  EXPECT_EQ(j->format, "jpeg");
  EXPECT_FALSE(probeImageSize("GIF89a......................"));
  EXPECT_FALSE(probeImageSize(std::string("\xff\xd8\xff", 3)));
}

TEST(DecodeFrameJson, RefusesADecompressionBombBeforeDecoding) {
  // A PNG header claiming 60000 x 60000 px (3.6 G pixels): refused from the header alone.
  std::string bomb = pngBytes(8, 6);
  const unsigned char dims[8] = {0, 0, 0xea, 0x60, 0, 0, 0xea, 0x60};
  bomb.replace(16, 8, reinterpret_cast<const char*>(dims), 8);
  json b = validFrame();
  b["image"]["data"] = base64Encode(bomb);
  expectRejected(b, "image");
}

TEST(DecodeFrameParts, DecodesMultipartAndRefusesDataInMeta) {
  json meta = validFrame();
  const std::string image = pngBytes(8, 6);
  const std::string scan = scanBytes({{1, 2, 3, 0.5f}, {4, 5, 6, 0}, {-7, 8, -9, 1}});
  meta["image"].erase("data");
  meta["scan"].erase("data");
  const std::string meta_text = meta.dump();
  const Frame f = decodeFrameParts(FrameParts{meta_text, image, scan}, context());
  EXPECT_EQ(f.points_lidar.rows(), 3);
  EXPECT_EQ(f.image_bgr.rows, 6);

  const std::string with_data = validFrame().dump();
  EXPECT_THROW((void)decodeFrameParts(FrameParts{with_data, image, scan}, context()), Error);
}

}  // namespace
}  // namespace semmap::api

#pragma once
// What fuzz_frame_json, fuzz_frame_parts and fuzz_make_seeds share: the decode context of
// tests/api/frame_codec_test.cpp, the input layout of fuzz_frame_parts, and the properties of
// every frame the decoder accepts (api/frame_codec.hpp's contract).
#include <opencv2/core.hpp>
#include <optional>
#include <string_view>

#include "api/frame_codec.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace semmap::fuzz {

/// A map at 50° N, 10° E, 100 m; WGS84 converted by a linear stand-in for the map's ENU frame.
inline api::FrameDecodeContext frameDecodeContext() {
  api::FrameDecodeContext c;
  c.to_enu = [](const GeoPoint& p) {
    return Eigen::Vector3d((p.lon_deg - 10.0) * 1e5, (p.lat_deg - 50.0) * 1e5, p.alt_m - 100.0);
  };
  c.map_origin = GeoPoint{50.0, 10.0, 100.0};
  return c;
}

/// fuzz_frame_parts' input: meta JSON [kPartSeparator image bytes [kPartSeparator scan bytes]],
/// the parts as httplib hands them over after splitting a multipart body; an empty part is one
/// the client did not send.
inline constexpr std::string_view kPartSeparator = "\n--semmap-fuzz-part--\n";

inline api::FrameParts splitParts(std::string_view input) {
  const auto next = [&input]() -> std::optional<std::string_view> {
    const auto at = input.find(kPartSeparator);
    const std::string_view part = input.substr(0, at);
    input = at == std::string_view::npos ? std::string_view() : input.substr(at + kPartSeparator.size());
    if (part.empty()) return std::nullopt;
    return part;
  };
  api::FrameParts parts;
  parts.meta_json = next().value_or(std::string_view());
  parts.image = next();
  parts.scan = next();
  return parts;
}

inline void checkDecodedFrame(const Frame& f, const api::FrameLimits& limits) {
  const auto n = static_cast<std::size_t>(f.points_lidar.rows());
  FUZZ_CHECK(n >= 1 && n <= limits.max_points && f.points_lidar.cols() == 4 && f.points_lidar.allFinite());
  FUZZ_CHECK(f.points_lidar.col(3).minCoeff() >= 0.0f && f.points_lidar.col(3).maxCoeff() <= 1.0f);
  FUZZ_CHECK(f.pose.has_value() && f.pose->T_world_lidar.matrix().allFinite());
  if (f.hasImage()) {
    FUZZ_CHECK(f.image_bgr.type() == CV_8UC3);
    FUZZ_CHECK(f.image_bgr.cols <= limits.max_image_side_px && f.image_bgr.rows <= limits.max_image_side_px);
    FUZZ_CHECK(static_cast<std::size_t>(f.image_bgr.total()) <= limits.max_image_pixels);
    FUZZ_CHECK(f.camera.width == f.image_bgr.cols && f.camera.height == f.image_bgr.rows);
  }
}

}  // namespace semmap::fuzz

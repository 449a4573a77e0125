#pragma once
// Decoding of frames pushed by robots (POST /v1/frames) into semmap::Frame.
//
// Two encodings of the same content (field reference: docs/api.md and api/openapi.yaml):
//  * application/json: one object with `stamp_ns`, `camera`, `T_camera_lidar`, `pose`, and the
//    binary parts base64-encoded in `image.data` (PNG, JPEG or raw bgr8) and `scan.data`
//    (little-endian float32 x, y, z, intensity per point, lidar frame).
//  * multipart/form-data: a `meta` part holding the same JSON without the data fields, an
//    `image` part (PNG / JPEG bytes) and a `scan` part (the raw float32 bytes).
// Everything is validated before any large allocation: image dimensions are read from the
// PNG / JPEG header and bounded before decoding (no decompression bombs), point counts are
// bounded, every number must be finite, transforms must be rigid. Violations throw
// semmap::Error(kInvalidArgument or kCorrupt) naming the field, e.g. "scan.data".
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "api/query.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap::api {

struct FrameLimits {
  std::size_t max_points = 2'000'000;      // laser points per frame (a 128-beam lidar: ~260k)
  int max_image_side_px = 8192;            // width and height bound
  std::size_t max_image_pixels = 33'554'432;  // 32 MP: bounds the decoded image to ~100 MB
};

struct FrameDecodeContext {
  FrameLimits limits;
  /// Converts WGS84 poses into the map's ENU frame (for `pose.position_wgs84`).
  GeoToEnu to_enu;
  /// The map's geodetic origin, stored in Frame::pose->enu_origin.
  GeoPoint map_origin;
};

/// The multipart form: the JSON `meta` part and the raw bytes of the other two parts.
struct FrameParts {
  std::string_view meta_json;
  std::optional<std::string_view> image;  // PNG / JPEG bytes
  std::optional<std::string_view> scan;   // float32 LE x, y, z, intensity per point
};

/// Decodes an application/json frame body.
Frame decodeFrameJson(std::string_view body, const FrameDecodeContext& context);
/// Decodes a multipart frame.
Frame decodeFrameParts(const FrameParts& parts, const FrameDecodeContext& context);

/// Image size read from a PNG (IHDR) or baseline / progressive JPEG (SOFn) header without
/// decoding it; std::nullopt when the bytes are neither or the header is malformed.
struct ImageSize {
  int width = 0;
  int height = 0;
  std::string format;  // "png" or "jpeg"
};
std::optional<ImageSize> probeImageSize(std::string_view bytes);

}  // namespace semmap::api

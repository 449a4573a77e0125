#include "api/frame_codec.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "api/base64.hpp"
#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

using nlohmann::json;

static_assert(std::endian::native == std::endian::little, "scan decoding assumes a little-endian host");

constexpr std::size_t kBytesPerPoint = 4 * sizeof(float);
constexpr int kMaxJsonDepth = 16;
constexpr double kMaxCoordinate_m = 1e7;
constexpr double kMaxPointRange_m = 1000.0;

[[noreturn]] void invalid(const std::string& field, const std::string& message) {
  throw Error(ErrorKind::kInvalidArgument, field, message);
}
[[noreturn]] void corrupt(const std::string& field, const std::string& message) {
  throw Error(ErrorKind::kCorrupt, field, message);
}

/// Rejects pathological JSON (deep nesting) before nlohmann builds a DOM of it: a 64 MB body
/// of '[' would otherwise allocate gigabytes.
struct DepthGuard : json::json_sax_t {
  int depth = 0;
  bool too_deep = false;
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return enter(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return leave(); }
  bool start_array(std::size_t) override { return enter(); }
  bool end_array() override { return leave(); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }
  bool enter() {
    too_deep = ++depth > kMaxJsonDepth;
    return !too_deep;
  }
  bool leave() {
    --depth;
    return true;
  }
};

json parseJson(std::string_view text, const std::string& field) {
  DepthGuard guard;
  const bool ok = json::sax_parse(text.begin(), text.end(), &guard);
  if (guard.too_deep) invalid(field, "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  if (!ok) corrupt(field, "not valid JSON");
  json value = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) corrupt(field, "not valid JSON");
  if (!value.is_object()) invalid(field, "must be a JSON object");
  return value;
}

const json* member(const json& object, const char* name) {
  const auto it = object.find(name);
  return it == object.end() ? nullptr : &*it;
}

const json& requiredMember(const json& object, const char* name, const std::string& prefix) {
  const json* v = member(object, name);
  if (!v) invalid(prefix + name, "is required");
  return *v;
}

double finiteNumber(const json& v, const std::string& field) {
  if (!v.is_number()) invalid(field, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) invalid(field, "must be finite");
  return d;
}

std::vector<double> numberArray(const json& v, const std::string& field, std::size_t n) {
  if (!v.is_array() || v.size() != n) invalid(field, "must be an array of " + std::to_string(n) + " numbers");
  std::vector<double> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back(finiteNumber(v[i], field + "[" + std::to_string(i) + "]"));
  return out;
}

int intInRange(const json& v, const std::string& field, int min, int max) {
  if (!v.is_number_integer()) invalid(field, "must be an integer");
  const auto i = v.get<long long>();
  if (i < min || i > max) invalid(field, "must be between " + std::to_string(min) + " and " + std::to_string(max));
  return static_cast<int>(i);
}

std::string boundedText(const json& v, const std::string& field, std::size_t max_len) {
  if (!v.is_string()) invalid(field, "must be a string");
  const auto& s = v.get_ref<const std::string&>();
  if (s.empty() || s.size() > max_len) invalid(field, "must be 1 to " + std::to_string(max_len) + " characters");
  for (unsigned char c : s)
    if (c < 0x20 || c >= 0x7f) invalid(field, "must be printable ASCII");
  return s;
}

/// A rigid 4×4 transform given as 16 numbers, row-major.
Eigen::Isometry3d rigidTransform(const json& v, const std::string& field) {
  const auto m = numberArray(v, field, 16);
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = m[static_cast<std::size_t>(4 * r + c)];
  if (std::abs(T(3, 0)) > 1e-9 || std::abs(T(3, 1)) > 1e-9 || std::abs(T(3, 2)) > 1e-9 || std::abs(T(3, 3) - 1) > 1e-9)
    invalid(field, "last row must be 0 0 0 1");
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 || R.determinant() <= 0)
    invalid(field, "rotation part must be orthonormal with determinant +1 (a rigid transform)");
  if (T.topRightCorner<3, 1>().cwiseAbs().maxCoeff() > kMaxCoordinate_m)
    invalid(field, "translation exceeds " + std::to_string(static_cast<long long>(kMaxCoordinate_m)) + " m");
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = R;
  iso.translation() = T.topRightCorner<3, 1>();
  return iso;
}

std::int64_t readStamp(const json& body) {
  const json& v = requiredMember(body, "stamp_ns", "");
  if (!v.is_number_integer()) invalid("stamp_ns", "must be an integer (nanoseconds)");
  if (v.is_number_unsigned()) {
    if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) invalid("stamp_ns", "out of range");
  } else if (v.get<std::int64_t>() < 0) {
    invalid("stamp_ns", "must not be negative");
  }
  return v.get<std::int64_t>();
}

CameraModel readCamera(const json& v, const FrameLimits& limits) {
  if (!v.is_object()) invalid("camera", "must be an object");
  CameraModel cam;
  const auto k = numberArray(requiredMember(v, "K", "camera."), "camera.K", 9);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) cam.K(r, c) = k[static_cast<std::size_t>(3 * r + c)];
  if (const json* d = member(v, "distortion")) {
    const auto dist = numberArray(*d, "camera.distortion", 5);
    for (int i = 0; i < 5; ++i) cam.distortion[i] = dist[static_cast<std::size_t>(i)];
  }
  cam.width = intInRange(requiredMember(v, "width", "camera."), "camera.width", 1, limits.max_image_side_px);
  cam.height = intInRange(requiredMember(v, "height", "camera."), "camera.height", 1, limits.max_image_side_px);
  std::string why;
  if (!cam.isValid(&why)) invalid("camera", why.empty() ? "invalid camera model" : why);
  return cam;
}

Pose readPose(const json& v, const FrameDecodeContext& context) {
  if (!v.is_object()) invalid("pose", "must be an object");
  Pose pose;
  pose.source = "http";
  pose.enu_origin = context.map_origin;
  const json* matrix = member(v, "T_world_lidar");
  const json* position = member(v, "position_wgs84");
  if (matrix && position) invalid("pose.position_wgs84", "conflicts with pose.T_world_lidar: give one of them");
  if (matrix) {
    pose.T_world_lidar = rigidTransform(*matrix, "pose.T_world_lidar");
  } else if (position) {
    const auto p = numberArray(*position, "pose.position_wgs84", 3);
    const GeoPoint geo{p[0], p[1], p[2]};
    if (!geo.isValid() || std::abs(geo.alt_m) > 1e5)
      invalid("pose.position_wgs84", "must be [lat_deg, lon_deg, alt_m] with |lat| <= 90, |lon| <= 180");
    const auto q = numberArray(requiredMember(v, "orientation_enu_xyzw", "pose."), "pose.orientation_enu_xyzw", 4);
    Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
    if (std::abs(quat.norm() - 1.0) > 1e-3) invalid("pose.orientation_enu_xyzw", "must be a unit quaternion (x, y, z, w)");
    quat.normalize();
    pose.T_world_lidar = Eigen::Isometry3d::Identity();
    pose.T_world_lidar.linear() = quat.toRotationMatrix();
    pose.T_world_lidar.translation() = context.to_enu(geo);
  } else {
    invalid("pose", "needs T_world_lidar (16 numbers, map ENU) or position_wgs84 + orientation_enu_xyzw");
  }
  if (const json* cov = member(v, "covariance")) {
    const auto c = numberArray(*cov, "pose.covariance", 36);
    for (int r = 0; r < 6; ++r)
      for (int col = 0; col < 6; ++col) pose.covariance(r, col) = c[static_cast<std::size_t>(6 * r + col)];
  }
  return pose;
}

PointMatrix decodeScan(std::string_view bytes, const json* declared_points, const FrameLimits& limits) {
  if (bytes.size() % kBytesPerPoint != 0)
    invalid("scan.data", "length " + std::to_string(bytes.size()) + " is not a multiple of 16 (x, y, z, intensity float32)");
  const std::size_t n = bytes.size() / kBytesPerPoint;
  if (n == 0) invalid("scan.data", "holds no points");
  if (n > limits.max_points)
    invalid("scan.data", std::to_string(n) + " points exceed the limit of " + std::to_string(limits.max_points));
  if (declared_points && (!declared_points->is_number_unsigned() || declared_points->get<std::uint64_t>() != n))
    invalid("scan.points", "does not match the " + std::to_string(n) + " points in scan.data");
  PointMatrix points(static_cast<Eigen::Index>(n), 4);
  std::memcpy(points.data(), bytes.data(), bytes.size());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const auto row = points.row(i);
    if (!row.allFinite()) invalid("scan.data", "point " + std::to_string(i) + " is not finite");
    if (row.head<3>().cwiseAbs().maxCoeff() > kMaxPointRange_m)
      invalid("scan.data", "point " + std::to_string(i) + " lies further than 1000 m from the lidar");
    if (row(3) < 0.0f || row(3) > 1.0f)
      invalid("scan.data", "intensity of point " + std::to_string(i) + " is outside [0, 1]");
  }
  return points;
}

void checkImageSize(int width, int height, const FrameLimits& limits) {
  if (width <= 0 || height <= 0 || width > limits.max_image_side_px || height > limits.max_image_side_px ||
      static_cast<std::size_t>(width) * static_cast<std::size_t>(height) > limits.max_image_pixels)
    invalid("image", std::to_string(width) + "x" + std::to_string(height) + " px exceeds the limit of " +
                         std::to_string(limits.max_image_side_px) + " px per side and " +
                         std::to_string(limits.max_image_pixels) + " pixels");
}

cv::Mat decodeCompressedImage(std::string_view bytes, const std::string& declared, const FrameLimits& limits) {
  const auto size = probeImageSize(bytes);
  if (!size) corrupt("image.data", "is not a PNG or JPEG image");
  if (!declared.empty() && declared != size->format)
    invalid("image.encoding", "says " + declared + " but the data is " + size->format);
  checkImageSize(size->width, size->height, limits);
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    image = cv::imdecode(raw, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty() || image.cols != size->width || image.rows != size->height)
    corrupt("image.data", "could not be decoded as " + size->format);
  return image;
}

cv::Mat decodeRawBgr(std::string_view bytes, const json& image, const FrameLimits& limits) {
  const int w = intInRange(requiredMember(image, "width", "image."), "image.width", 1, limits.max_image_side_px);
  const int h = intInRange(requiredMember(image, "height", "image."), "image.height", 1, limits.max_image_side_px);
  checkImageSize(w, h, limits);
  if (bytes.size() != static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3)
    invalid("image.data", "bgr8 data must be width*height*3 bytes");
  cv::Mat out(h, w, CV_8UC3);
  std::memcpy(out.data, bytes.data(), bytes.size());
  return out;
}

std::string imageEncoding(const json* image) {
  if (!image) return "";
  if (!image->is_object()) invalid("image", "must be an object");
  const json* enc = member(*image, "encoding");
  if (!enc) return "";
  if (!enc->is_string() || (*enc != "png" && *enc != "jpeg" && *enc != "bgr8"))
    invalid("image.encoding", "must be png, jpeg or bgr8");
  return enc->get<std::string>();
}

/// Shared by both encodings once the binary parts are in hand.
Frame assembleFrame(const json& meta, std::optional<std::string_view> image_bytes,
                    std::optional<std::string_view> scan_bytes, const FrameDecodeContext& context) {
  Frame frame;
  frame.stamp_ns = readStamp(meta);
  frame.id = member(meta, "id") ? boundedText(meta["id"], "id", 128) : "http:" + std::to_string(frame.stamp_ns);
  frame.pose = readPose(requiredMember(meta, "pose", ""), context);

  const json* scan = member(meta, "scan");
  if (scan && !scan->is_object()) invalid("scan", "must be an object");
  if (scan && member(*scan, "encoding") && (*scan)["encoding"] != "xyzi_f32le")
    invalid("scan.encoding", "must be xyzi_f32le");
  if (!scan_bytes) invalid("scan", "is required: a frame without laser points adds nothing to the map");
  frame.points_lidar = decodeScan(*scan_bytes, scan ? member(*scan, "points") : nullptr, context.limits);

  const json* image = member(meta, "image");
  const std::string encoding = imageEncoding(image);
  if (image_bytes) {
    frame.image_bgr = encoding == "bgr8" ? decodeRawBgr(*image_bytes, *image, context.limits)
                                         : decodeCompressedImage(*image_bytes, encoding, context.limits);
    frame.camera = readCamera(requiredMember(meta, "camera", ""), context.limits);
    frame.T_camera_lidar = rigidTransform(requiredMember(meta, "T_camera_lidar", ""), "T_camera_lidar");
    if (frame.camera.width != frame.image_bgr.cols || frame.camera.height != frame.image_bgr.rows)
      invalid("camera", "width/height " + std::to_string(frame.camera.width) + "x" + std::to_string(frame.camera.height) +
                            " do not match the image's " + std::to_string(frame.image_bgr.cols) + "x" +
                            std::to_string(frame.image_bgr.rows));
  }
  return frame;
}

std::size_t maxImageBytes(const FrameLimits& limits) { return limits.max_image_pixels * 3; }

}  // namespace

std::optional<ImageSize> probeImageSize(std::string_view b) {
  const auto byte = [&](std::size_t i) { return static_cast<std::uint32_t>(static_cast<unsigned char>(b[i])); };
  const auto be16 = [&](std::size_t i) { return (byte(i) << 8) | byte(i + 1); };
  const auto be32 = [&](std::size_t i) { return (be16(i) << 16) | be16(i + 2); };
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() >= 24 && std::memcmp(b.data(), kPng, 8) == 0 && b.substr(12, 4) == "IHDR") {
    const std::uint32_t w = be32(16), h = be32(20);
    if (w == 0 || h == 0 || w > 0x7fffffffu || h > 0x7fffffffu) return std::nullopt;
    return ImageSize{static_cast<int>(w), static_cast<int>(h), "png"};
  }
  if (b.size() >= 4 && byte(0) == 0xff && byte(1) == 0xd8) {
    // Walk the marker segments to the first start-of-frame (SOF0..SOF15 except DHT, JPG, DAC).
    std::size_t i = 2;
    while (i + 4 <= b.size()) {
      if (byte(i) != 0xff) return std::nullopt;
      const std::uint32_t marker = byte(i + 1);
      if (marker == 0xff) {  // fill byte
        ++i;
        continue;
      }
      if (marker == 0xd8 || (marker >= 0xd0 && marker <= 0xd7) || marker == 0x01) {
        i += 2;
        continue;
      }
      const std::uint32_t length = be16(i + 2);
      if (length < 2) return std::nullopt;
      const bool is_sof = marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
      if (is_sof) {
        if (i + 9 > b.size() || length < 7) return std::nullopt;
        const std::uint32_t h = be16(i + 5), w = be16(i + 7);
        if (w == 0 || h == 0) return std::nullopt;
        return ImageSize{static_cast<int>(w), static_cast<int>(h), "jpeg"};
      }
      if (marker == 0xd9 || marker == 0xda) return std::nullopt;  // end / scan before any frame header
      i += 2 + length;
    }
  }
  return std::nullopt;
}

Frame decodeFrameJson(std::string_view body, const FrameDecodeContext& context) {
  const json meta = parseJson(body, "body");
  std::optional<std::string> image, scan;
  if (const json* img = member(meta, "image")) {
    if (!img->is_object()) invalid("image", "must be an object");
    const json& data = requiredMember(*img, "data", "image.");
    if (!data.is_string()) invalid("image.data", "must be a base64 string");
    image = base64Decode(data.get_ref<const std::string&>(), maxImageBytes(context.limits));
    if (!image) invalid("image.data", "is not valid base64 or exceeds the image size limit");
  }
  if (const json* sc = member(meta, "scan")) {
    if (!sc->is_object()) invalid("scan", "must be an object");
    const json& data = requiredMember(*sc, "data", "scan.");
    if (!data.is_string()) invalid("scan.data", "must be a base64 string");
    scan = base64Decode(data.get_ref<const std::string&>(), context.limits.max_points * kBytesPerPoint);
    if (!scan) invalid("scan.data", "is not valid base64 or exceeds the point limit");
  }
  return assembleFrame(meta, image ? std::optional<std::string_view>(*image) : std::nullopt,
                       scan ? std::optional<std::string_view>(*scan) : std::nullopt, context);
}

Frame decodeFrameParts(const FrameParts& parts, const FrameDecodeContext& context) {
  const json meta = parseJson(parts.meta_json, "meta");
  for (const char* part : {"image", "scan"}) {
    const json* p = member(meta, part);
    if (p && p->is_object() && member(*p, "data"))
      invalid(std::string(part) + ".data", "belongs in its own multipart part, not in meta");
  }
  if (parts.image && parts.image->size() > maxImageBytes(context.limits))
    invalid("image", "part exceeds the image size limit");
  return assembleFrame(meta, parts.image, parts.scan, context);
}

}  // namespace semmap::api

#include "drivers/log_format.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <system_error>
#include <vector>

#include "drivers/dataset_files.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, "the semmap log codec assumes a little-endian host");

namespace {

/// A record tag as text for messages: printable bytes as they are, others as \xNN (a corrupt
/// tag's NUL bytes would otherwise end the message at "record '").
std::string printableTag(const char tag[4]) {
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<unsigned char>(tag[i]);
    if (c >= 0x20 && c < 0x7f) out += static_cast<char>(c);
    else out += std::string("\\x") + kHex[c >> 4] + kHex[c & 15];
  }
  return out;
}

constexpr std::array<char, 8> kMagic = {'S', 'E', 'M', 'M', 'A', 'P', 'L', 'G'};
// Version 1: PNG images. Version 2: header flag kRawImages may be set (images and pixel
// labels stored as raw pixels); a PNG log is still written as version 1, which older builds read.
constexpr std::uint32_t kVersionPng = 1;
constexpr std::uint32_t kVersionFlags = 2;
constexpr std::uint32_t kRawImages = 1u;
constexpr std::uint32_t kFileHeaderSize = 24;    // magic, version, header size, flags, reserved
constexpr std::uint32_t kRecordHeaderSize = 16;  // tag, u64 size, u32 crc
constexpr char kInfoTag[4] = {'I', 'N', 'F', 'O'};
constexpr char kFrameTag[4] = {'F', 'R', 'A', 'M'};
constexpr char kEndTag[4] = {'E', 'N', 'D', ' '};

// ---- encoding -------------------------------------------------------------------------------

class Encoder {
 public:
  template <class T>
  void put(T value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  void putBytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    bytes_.insert(bytes_.end(), p, p + size);
  }
  void putString(const std::string& s) {
    put<std::uint32_t>(static_cast<std::uint32_t>(s.size()));
    putBytes(s.data(), s.size());
  }
  void putBlob(const std::vector<std::uint8_t>& blob) {
    put<std::uint64_t>(blob.size());
    putBytes(blob.data(), blob.size());
  }
  template <class Matrix>
  void putMatrix(const Matrix& m) {  // row-major doubles
    for (int r = 0; r < m.rows(); ++r)
      for (int c = 0; c < m.cols(); ++c) put<double>(m(r, c));
  }
  void putIsometry(const Eigen::Isometry3d& T) { putMatrix(T.matrix()); }
  void putGeo(const std::optional<GeoPoint>& g) {
    put<std::uint8_t>(g ? 1 : 0);
    if (g) {
      put(g->lat_deg);
      put(g->lon_deg);
      put(g->alt_m);
    }
  }
  std::vector<std::uint8_t>& bytes() { return bytes_; }

 private:
  std::vector<std::uint8_t> bytes_;
};

class Decoder {
 public:
  Decoder(std::span<const std::uint8_t> bytes, std::string where) : bytes_(bytes), where_(std::move(where)) {}

  template <class T>
  T get(const char* field) {
    need(sizeof(T), field);
    T value;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::span<const std::uint8_t> getSpan(std::size_t size, const char* field) {
    need(size, field);
    const auto span = bytes_.subspan(pos_, size);
    pos_ += size;
    return span;
  }
  std::string getString(const char* field) {
    const auto size = get<std::uint32_t>(field);
    const auto span = getSpan(size, field);
    return {reinterpret_cast<const char*>(span.data()), span.size()};
  }
  std::span<const std::uint8_t> getBlob(const char* field) {
    const auto size = get<std::uint64_t>(field);
    if (size > remaining()) fail(field, "length " + std::to_string(size) + " runs past the record");
    return getSpan(static_cast<std::size_t>(size), field);
  }
  bool getFlag(const char* field) {
    const auto v = get<std::uint8_t>(field);
    if (v > 1) fail(field, "flag byte is " + std::to_string(v) + ", expected 0 or 1");
    return v == 1;
  }
  template <int R, int C>
  Eigen::Matrix<double, R, C> getMatrix(const char* field) {
    Eigen::Matrix<double, R, C> m;
    for (int r = 0; r < R; ++r)
      for (int c = 0; c < C; ++c) m(r, c) = get<double>(field);
    if (!m.allFinite()) fail(field, "non-finite value");
    return m;
  }
  Eigen::Isometry3d getIsometry(const char* field) {
    Eigen::Isometry3d T;
    T.matrix() = getMatrix<4, 4>(field);
    return T;
  }
  std::optional<GeoPoint> getGeo(const char* field) {
    if (!getFlag(field)) return std::nullopt;
    GeoPoint g;
    g.lat_deg = get<double>(field);
    g.lon_deg = get<double>(field);
    g.alt_m = get<double>(field);
    if (!g.isValid()) fail(field, "invalid geodetic point");
    return g;
  }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  [[noreturn]] void fail(const char* field, const std::string& message) const {
    throw Error(ErrorKind::kCorrupt, where_, std::string(field) + ": " + message);
  }

 private:
  void need(std::size_t size, const char* field) const {
    if (size > remaining()) fail(field, "record ends early (truncated or wrong sizes)");
  }
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
  std::string where_;
};

std::vector<std::uint8_t> encodePng(const cv::Mat& image) {
  std::vector<std::uint8_t> png;
  // Level 1: PNG is lossless at every level; logs favour recording speed over size.
  if (!cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, 1}))
    throw Error(ErrorKind::kInternal, "png", "OpenCV failed to encode an image");
  return png;
}

/// Raw pixels: u32 rows, u32 cols, rows × cols × channels bytes (row-major, no padding).
std::vector<std::uint8_t> encodeRaw(const cv::Mat& image) {
  const cv::Mat m = image.isContinuous() ? image : image.clone();
  std::vector<std::uint8_t> out(8 + m.total() * m.elemSize());
  const auto rows = static_cast<std::uint32_t>(m.rows), cols = static_cast<std::uint32_t>(m.cols);
  std::memcpy(out.data(), &rows, 4);
  std::memcpy(out.data() + 4, &cols, 4);
  std::memcpy(out.data() + 8, m.data, m.total() * m.elemSize());
  return out;
}

cv::Mat decodeRaw(std::span<const std::uint8_t> blob, int expected_type, Decoder& d, const char* field) {
  if (blob.size() < 8) d.fail(field, "raw image shorter than its size header");
  std::uint32_t rows = 0, cols = 0;
  std::memcpy(&rows, blob.data(), 4);
  std::memcpy(&cols, blob.data() + 4, 4);
  const std::size_t channels = static_cast<std::size_t>(CV_MAT_CN(expected_type));
  if (rows == 0 || cols == 0 || rows > 65535 || cols > 65535 || blob.size() - 8 != std::size_t{rows} * cols * channels)
    d.fail(field, "raw image of " + std::to_string(rows) + " x " + std::to_string(cols) + " does not match its " +
                      std::to_string(blob.size() - 8) + " bytes");
  cv::Mat image(static_cast<int>(rows), static_cast<int>(cols), expected_type);
  std::memcpy(image.data, blob.data() + 8, blob.size() - 8);
  return image;
}

/// Deflate expands data at most 1032:1, so a PNG of N bytes holds at most 1032·N bytes of
/// (filtered) 8-bit pixels.
constexpr std::uint64_t kMaxDeflateRatio = 1032;

/// Checks what the PNG's IHDR announces before OpenCV allocates the image it describes: the
/// 8-bit greyscale (pixel labels) or colour (images) PNG the writer stores, no side above 65535
/// (as raw images), and no more pixels than the PNG's bytes can hold. A few bytes announcing
/// 30000 x 30000 pixels would otherwise allocate 2.7 GB before decoding fails.
void checkPngHeader(std::span<const std::uint8_t> png, int expected_type, Decoder& d, const char* field) {
  static constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  constexpr std::size_t kIhdrEnd = 8 + 8 + 13;  // signature, chunk length + type, IHDR data
  if (png.size() < kIhdrEnd || std::memcmp(png.data(), kSignature, 8) != 0 || std::memcmp(png.data() + 12, "IHDR", 4) != 0)
    d.fail(field, "not a PNG (no signature and IHDR header)");
  const auto be32 = [&](std::size_t at) {
    return std::uint32_t{png[at]} << 24 | std::uint32_t{png[at + 1]} << 16 | std::uint32_t{png[at + 2]} << 8 | png[at + 3];
  };
  const std::uint32_t width = be32(16), height = be32(20);
  const std::uint8_t bit_depth = png[24], colour_type = png[25];
  const int channels = CV_MAT_CN(expected_type);
  if (bit_depth != 8 || colour_type != (channels == 3 ? 2 : 0))  // PNG colour types: 2 RGB, 0 grey
    d.fail(field, std::string("PNG is not 8-bit ") + (channels == 3 ? "colour" : "greyscale"));
  const std::uint64_t pixel_bytes = std::uint64_t{width} * height * static_cast<std::uint64_t>(channels);
  if (width == 0 || height == 0 || width > 65535 || height > 65535 || pixel_bytes > kMaxDeflateRatio * png.size())
    d.fail(field, "PNG header announces " + std::to_string(width) + " x " + std::to_string(height) +
                      " pixels, more than its " + std::to_string(png.size()) + " bytes can hold");
}

cv::Mat decodePng(std::span<const std::uint8_t> png, int expected_type, Decoder& d, const char* field) {
  checkPngHeader(png, expected_type, d, field);
  cv::Mat image;
  try {
    image = cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8UC1, const_cast<std::uint8_t*>(png.data())),
                         cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty()) d.fail(field, "not a decodable PNG");
  if (image.type() != expected_type) d.fail(field, "PNG has the wrong channel count / depth");
  return image;
}

void encodeInfo(Encoder& e, const SourceInfo& info) {
  e.putString(info.format);
  e.putString(info.path);
  e.put<std::uint8_t>(info.has_images);
  e.put<std::uint8_t>(info.has_scans);
  e.put<std::uint8_t>(info.has_point_labels);
  e.put<std::uint8_t>(info.has_pixel_labels);
  e.put<std::uint8_t>(info.has_poses);
  e.putString(info.pose_source);
  e.putGeo(info.geo_origin);
  e.putString(info.calibration_summary);
  e.put<std::uint8_t>(info.true_T_camera_lidar ? 1 : 0);
  if (info.true_T_camera_lidar) e.putIsometry(*info.true_T_camera_lidar);
}

/// The recorded source's SourceInfo; frames and sizes are filled from the log itself.
SourceInfo decodeInfo(Decoder& d) {
  SourceInfo info;
  info.recorded_format = d.getString("info.format");
  info.recorded_path = d.getString("info.path");
  info.has_images = d.getFlag("info.has_images");
  info.has_scans = d.getFlag("info.has_scans");
  info.has_point_labels = d.getFlag("info.has_point_labels");
  info.has_pixel_labels = d.getFlag("info.has_pixel_labels");
  info.has_poses = d.getFlag("info.has_poses");
  info.pose_source = d.getString("info.pose_source");
  info.geo_origin = d.getGeo("info.geo_origin");
  info.calibration_summary = d.getString("info.calibration");
  if (d.getFlag("info.true_T_camera_lidar")) info.true_T_camera_lidar = d.getIsometry("info.true_T_camera_lidar");
  return info;
}

void encodeFrame(Encoder& e, const Frame& f, LogImageCodec codec) {
  const auto encode = [codec](const cv::Mat& m) { return codec == LogImageCodec::kRaw ? encodeRaw(m) : encodePng(m); };
  e.put<std::int64_t>(f.stamp_ns);
  e.putString(f.id);
  e.putMatrix(f.camera.K);
  e.putMatrix(f.camera.distortion);
  e.put<std::int32_t>(f.camera.width);
  e.put<std::int32_t>(f.camera.height);
  e.putIsometry(f.T_camera_lidar);
  e.put<std::uint8_t>(f.pose ? 1 : 0);
  if (f.pose) {
    e.putIsometry(f.pose->T_world_lidar);
    e.putMatrix(f.pose->covariance);
    e.putString(f.pose->source);
    e.putGeo(f.pose->enu_origin);
  }
  e.putBlob(f.hasImage() ? encode(f.image_bgr) : std::vector<std::uint8_t>{});
  e.put<std::uint64_t>(static_cast<std::uint64_t>(f.points_lidar.rows()));
  e.putBytes(f.points_lidar.data(), static_cast<std::size_t>(f.points_lidar.size()) * sizeof(float));
  e.put<std::uint64_t>(f.point_labels.size());
  for (const ClassId c : f.point_labels) e.put<std::uint8_t>(c.value);
  e.putBlob(f.pixel_labels.empty() ? std::vector<std::uint8_t>{} : encode(f.pixel_labels));
}

/// The fields before the bulk data (so that pose() need not decode images).
void decodeFrameHead(Decoder& d, Frame& f) {
  f.stamp_ns = d.get<std::int64_t>("stamp_ns");
  f.id = d.getString("id");
  f.camera.K = d.getMatrix<3, 3>("camera.K");
  f.camera.distortion = d.getMatrix<5, 1>("camera.distortion");
  f.camera.width = d.get<std::int32_t>("camera.width");
  f.camera.height = d.get<std::int32_t>("camera.height");
  if (f.camera.width < 0 || f.camera.height < 0) d.fail("camera", "negative image size");
  f.T_camera_lidar = d.getIsometry("T_camera_lidar");
  if (d.getFlag("pose")) {
    Pose pose;
    pose.T_world_lidar = d.getIsometry("pose.T_world_lidar");
    pose.covariance = d.getMatrix<6, 6>("pose.covariance");
    pose.source = d.getString("pose.source");
    pose.enu_origin = d.getGeo("pose.enu_origin");
    f.pose = std::move(pose);
  }
}

Frame decodeFrame(Decoder& d, bool raw_images) {
  const auto decode = [&](std::span<const std::uint8_t> blob, int type, const char* field) {
    return raw_images ? decodeRaw(blob, type, d, field) : decodePng(blob, type, d, field);
  };
  Frame f;
  decodeFrameHead(d, f);
  if (const auto png = d.getBlob("image"); !png.empty()) f.image_bgr = decode(png, CV_8UC3, "image");
  const auto n = d.get<std::uint64_t>("points.count");
  if (n > d.remaining() / (4 * sizeof(float))) d.fail("points", "count " + std::to_string(n) + " runs past the record");
  const auto points = d.getSpan(static_cast<std::size_t>(n) * 4 * sizeof(float), "points");
  f.points_lidar.resize(static_cast<Eigen::Index>(n), 4);
  if (n > 0) std::memcpy(f.points_lidar.data(), points.data(), points.size());
  if (!f.points_lidar.allFinite()) d.fail("points", "NaN or infinite value");
  const auto labels = d.get<std::uint64_t>("point_labels.count");
  if (labels != 0 && labels != n) d.fail("point_labels", std::to_string(labels) + " labels for " + std::to_string(n) + " points");
  const auto label_bytes = d.getSpan(static_cast<std::size_t>(labels), "point_labels");
  f.point_labels.reserve(label_bytes.size());
  for (const std::uint8_t v : label_bytes) f.point_labels.emplace_back(v);
  if (const auto png = d.getBlob("pixel_labels"); !png.empty()) {
    f.pixel_labels = decode(png, CV_8UC1, "pixel_labels");
    if (f.hasImage() && f.pixel_labels.size() != f.image_bgr.size()) d.fail("pixel_labels", "size differs from the image");
  }
  if (d.remaining() != 0) d.fail("frame", std::to_string(d.remaining()) + " unexpected bytes after the last field");
  return f;
}

void validateForLog(const Frame& f) {
  const std::string where = "frame '" + f.id + "'";
  if (f.hasImage() && f.image_bgr.type() != CV_8UC3)
    throw Error(ErrorKind::kInvalidArgument, where + " image_bgr", "must be 8-bit 3-channel BGR");
  if (!f.pixel_labels.empty()) {
    if (f.pixel_labels.type() != CV_8UC1)
      throw Error(ErrorKind::kInvalidArgument, where + " pixel_labels", "must be CV_8UC1");
    if (f.hasImage() && f.pixel_labels.size() != f.image_bgr.size())
      throw Error(ErrorKind::kInvalidArgument, where + " pixel_labels", "size differs from the image");
  }
  if (!f.point_labels.empty() && f.point_labels.size() != static_cast<std::size_t>(f.points_lidar.rows()))
    throw Error(ErrorKind::kInvalidArgument, where + " point_labels", "count differs from the points");
  if (!f.points_lidar.allFinite()) throw Error(ErrorKind::kInvalidArgument, where + " points_lidar", "NaN or infinite value");
}

// ---- reading --------------------------------------------------------------------------------

struct RecordHeader {
  char tag[4];
  std::uint64_t size = 0;
  std::uint32_t crc = 0;
  std::uint64_t payload_offset = 0;
};

class LogFile {
 public:
  explicit LogFile(const fs::path& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw Error(ErrorKind::kIo, path.string(), "cannot open log for reading");
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    if (ec) throw Error(ErrorKind::kIo, path.string(), "cannot determine size: " + ec.message());
  }

  void readExact(std::uint64_t offset, void* out, std::size_t size, const std::string& what) {
    if (offset + size > size_) throw Error(ErrorKind::kCorrupt, path_.string(), what + " runs past the end of the file (truncated)");
    in_.seekg(static_cast<std::streamoff>(offset));
    if (!in_.read(static_cast<char*>(out), static_cast<std::streamsize>(size)))
      throw Error(ErrorKind::kIo, path_.string(), "read failed at byte " + std::to_string(offset));
  }

  RecordHeader readRecordHeader(std::uint64_t offset) {
    std::uint8_t raw[kRecordHeaderSize];
    readExact(offset, raw, sizeof raw, "record header at byte " + std::to_string(offset));
    RecordHeader h;
    std::memcpy(h.tag, raw, 4);
    std::memcpy(&h.size, raw + 4, 8);
    std::memcpy(&h.crc, raw + 12, 4);
    h.payload_offset = offset + kRecordHeaderSize;
    if (h.size > size_ - std::min(size_, h.payload_offset))
      throw Error(ErrorKind::kCorrupt, path_.string(),
                  "record '" + printableTag(h.tag) + "' at byte " + std::to_string(offset) + " announces " +
                      std::to_string(h.size) + " bytes but the file ends first (truncated)");
    return h;
  }

  std::vector<std::uint8_t> readPayload(const RecordHeader& h) {
    std::vector<std::uint8_t> payload(static_cast<std::size_t>(h.size));
    readExact(h.payload_offset, payload.data(), payload.size(), "record payload");
    if (crc32(payload) != h.crc)
      throw Error(ErrorKind::kCorrupt, path_.string(),
                  "CRC mismatch in record '" + printableTag(h.tag) + "' at byte " +
                      std::to_string(h.payload_offset - kRecordHeaderSize) + " (corrupted log)");
    return payload;
  }

  std::uint64_t size() const { return size_; }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
};

Frame readFrameRecord(LogFile& file, const RecordHeader& header, std::size_t index, bool raw_images) {
  const std::vector<std::uint8_t> payload = file.readPayload(header);
  Decoder d(payload, file.path().string() + " frame record " + std::to_string(index));
  return decodeFrame(d, raw_images);
}

bool tagIs(const RecordHeader& h, const char tag[4]) { return std::memcmp(h.tag, tag, 4) == 0; }

class SemmapLogSource final : public FrameSource {
 public:
  SemmapLogSource(fs::path path, SourceInfo info, std::vector<RecordHeader> frames, bool raw_images)
      : path_(std::move(path)), info_(std::move(info)), frames_(std::move(frames)), raw_images_(raw_images) {}
  const SourceInfo& info() const override { return info_; }

  Frame frame(std::size_t i) const override {
    requireFrameIndex(i, frames_.size(), path_.string());
    LogFile file(path_);  // one stream per call: frame() may run on several threads at once
    return readFrameRecord(file, frames_[i], i, raw_images_);
  }

  std::optional<Pose> pose(std::size_t i) const override { return head(i).pose; }
  std::int64_t stamp(std::size_t i) const override { return head(i).stamp_ns; }

 private:
  /// Frame i's stamp, pose and calibration, without decoding its image and scan.
  Frame head(std::size_t i) const {
    requireFrameIndex(i, frames_.size(), path_.string());
    LogFile file(path_);
    const std::vector<std::uint8_t> payload = file.readPayload(frames_[i]);  // CRC-checked
    Decoder d(payload, path_.string() + " frame record " + std::to_string(i));
    Frame head;
    decodeFrameHead(d, head);
    return head;
  }

  fs::path path_;
  SourceInfo info_;
  std::vector<RecordHeader> frames_;
  bool raw_images_ = false;
};

}  // namespace

bool isSemmapLog(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<char, 8> magic{};
  return in.read(magic.data(), magic.size()) && magic == kMagic;
}

LogWriter::LogWriter(const fs::path& path, const SourceInfo& recorded, LogImageCodec codec)
    : path_(path), partial_(fs::path(path.string() + ".partial")), codec_(codec) {
  out_.open(partial_, std::ios::binary | std::ios::trunc);
  if (!out_) throw Error(ErrorKind::kIo, partial_.string(), "cannot create log file");
  Encoder header;
  header.putBytes(kMagic.data(), kMagic.size());
  const bool raw = codec == LogImageCodec::kRaw;
  header.put<std::uint32_t>(raw ? kVersionFlags : kVersionPng);
  header.put<std::uint32_t>(kFileHeaderSize);
  header.put<std::uint32_t>(raw ? kRawImages : 0u);  // flags
  header.put<std::uint32_t>(0);  // reserved
  out_.write(reinterpret_cast<const char*>(header.bytes().data()), static_cast<std::streamsize>(header.bytes().size()));
  Encoder info;
  encodeInfo(info, recorded);
  writeRecord(kInfoTag, info.bytes());
}

LogWriter::~LogWriter() {
  if (closed_) return;
  out_.close();
  std::error_code ec;
  fs::remove(partial_, ec);
}

void LogWriter::writeRecord(const char tag[4], const std::vector<std::uint8_t>& payload) {
  Encoder header;
  header.putBytes(tag, 4);
  header.put<std::uint64_t>(payload.size());
  header.put<std::uint32_t>(crc32(payload));
  out_.write(reinterpret_cast<const char*>(header.bytes().data()), static_cast<std::streamsize>(header.bytes().size()));
  out_.write(reinterpret_cast<const char*>(payload.data()), static_cast<std::streamsize>(payload.size()));
  if (!out_) throw Error(ErrorKind::kIo, partial_.string(), "write failed (disk full?)");
}

void LogWriter::append(const Frame& frame) {
  if (closed_) throw Error(ErrorKind::kConflict, path_.string(), "log already closed");
  validateForLog(frame);
  Encoder e;
  encodeFrame(e, frame, codec_);
  writeRecord(kFrameTag, e.bytes());
  ++frames_;
}

void LogWriter::close() {
  if (closed_) return;
  Encoder end;
  end.put<std::uint64_t>(frames_);
  writeRecord(kEndTag, end.bytes());
  out_.flush();
  out_.close();
  if (!out_) throw Error(ErrorKind::kIo, partial_.string(), "write failed on close");
  std::error_code ec;
  fs::rename(partial_, path_, ec);
  if (ec) throw Error(ErrorKind::kIo, path_.string(), "cannot move the finished log into place: " + ec.message());
  closed_ = true;
}

std::unique_ptr<FrameSource> openSemmapLog(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(ErrorKind::kNotFound, path.string(), "log file not found");
  LogFile file(path);
  std::uint8_t header[kFileHeaderSize];
  if (file.size() < kFileHeaderSize) throw Error(ErrorKind::kCorrupt, path.string(), "too short for a semmap log header");
  file.readExact(0, header, sizeof header, "file header");
  if (std::memcmp(header, kMagic.data(), kMagic.size()) != 0)
    throw Error(ErrorKind::kCorrupt, path.string(), "not a semmap log (bad magic)");
  std::uint32_t version = 0, header_size = 0, flags = 0;
  std::memcpy(&version, header + 8, 4);
  std::memcpy(&header_size, header + 12, 4);
  std::memcpy(&flags, header + 16, 4);
  if (version != kVersionPng && version != kVersionFlags)
    throw Error(ErrorKind::kUnsupported, path.string(),
                "log version " + std::to_string(version) + " (this build reads versions 1 and 2)");
  if ((version == kVersionPng && flags != 0) || (flags & ~kRawImages) != 0)
    throw Error(ErrorKind::kUnsupported, path.string(),
                "log version " + std::to_string(version) + " with unknown header flags " + std::to_string(flags));
  const bool raw_images = (flags & kRawImages) != 0;
  if (header_size < kFileHeaderSize || header_size > file.size())
    throw Error(ErrorKind::kCorrupt, path.string(), "bad header size " + std::to_string(header_size));

  std::uint64_t offset = header_size;
  const RecordHeader info_header = file.readRecordHeader(offset);
  if (!tagIs(info_header, kInfoTag)) throw Error(ErrorKind::kCorrupt, path.string(), "first record is not INFO");
  const std::vector<std::uint8_t> info_payload = file.readPayload(info_header);
  Decoder info_decoder(info_payload, path.string() + " INFO record");
  SourceInfo info = decodeInfo(info_decoder);
  offset = info_header.payload_offset + info_header.size;

  std::vector<RecordHeader> frames;
  std::optional<std::uint64_t> end_count;
  while (offset < file.size()) {
    const RecordHeader h = file.readRecordHeader(offset);
    offset = h.payload_offset + h.size;
    if (tagIs(h, kFrameTag)) {
      frames.push_back(h);
    } else if (tagIs(h, kEndTag)) {
      const std::vector<std::uint8_t> payload = file.readPayload(h);
      Decoder d(payload, path.string() + " END record");
      end_count = d.get<std::uint64_t>("frame_count");
      if (offset != file.size()) throw Error(ErrorKind::kCorrupt, path.string(), "bytes after the END record");
    } else {
      throw Error(ErrorKind::kCorrupt, path.string(),
                  "unknown record tag '" + printableTag(h.tag) + "' at byte " + std::to_string(h.payload_offset - kRecordHeaderSize));
    }
  }
  if (!end_count) throw Error(ErrorKind::kCorrupt, path.string(), "no END record (truncated, or the recording was interrupted)");
  if (*end_count != frames.size())
    throw Error(ErrorKind::kCorrupt, path.string(),
                "END record counts " + std::to_string(*end_count) + " frames but the log holds " + std::to_string(frames.size()));

  info.format = "semmap-log";
  info.path = path.string();
  info.frames = frames.size();
  if (!frames.empty()) {
    // Sizes of the first frame, as every source reports them (this also checks its CRC early).
    const Frame first = readFrameRecord(file, frames.front(), 0, raw_images);
    info.image_width = first.image_bgr.cols;
    info.image_height = first.image_bgr.rows;
    info.points_per_scan = static_cast<std::size_t>(first.points_lidar.rows());
  }
  return std::make_unique<SemmapLogSource>(path, std::move(info), std::move(frames), raw_images);
}

}  // namespace semmap

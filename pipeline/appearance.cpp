#include "pipeline/appearance.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <memory>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr double kPi = 3.14159265358979323846;
using namespace feature_col;

/// Per-byte lookup tables so the per-pixel loop does no arithmetic beyond additions.
struct Tables {
  std::array<std::uint8_t, 256> hue_bin{};  // bin k is centred on k·24°, so pure red is bin 0
  std::array<std::uint8_t, 256> sat_bin{};
  std::array<double, 256> hue_cos{}, hue_sin{};

  Tables() {
    for (int b = 0; b < 256; ++b) {
      const double turns = b / 256.0;  // OpenCV's _FULL hue: 256 steps per circle
      hue_bin[b] = static_cast<std::uint8_t>(static_cast<int>(std::floor(turns * kBins + 0.5)) % kBins);
      sat_bin[b] = static_cast<std::uint8_t>(std::min(kBins - 1, b * kBins / 256));
      hue_cos[b] = std::cos(2 * kPi * turns);
      hue_sin[b] = std::sin(2 * kPi * turns);
    }
  }
};

const Tables& tables() {
  static const Tables t;
  return t;
}

/// Statistics of one window, accumulated over its pixels.
struct WindowStats {
  std::array<float, kBins> hue{}, sat{};
  float chromatic = 0;
  double cos_sum = 0, sin_sum = 0;
  // Integer sums of saturation bytes: the variance of a flat patch comes out exactly zero.
  std::int64_t sat_sum = 0, sat_sq_sum = 0;
  int pixels = 0;
};

WindowStats accumulateWindow(const AppearanceImage& img, int cu, int cv_, int half, std::uint8_t min_sat,
                             std::uint8_t min_val) {
  const Tables& t = tables();
  WindowStats w;
  const int u0 = std::max(0, cu - half), u1 = std::min(img.width() - 1, cu + half);
  const int v0 = std::max(0, cv_ - half), v1 = std::min(img.height() - 1, cv_ + half);
  for (int v = v0; v <= v1; ++v) {
    const std::uint8_t* H = img.hue.ptr<std::uint8_t>(v);
    const std::uint8_t* S = img.saturation.ptr<std::uint8_t>(v);
    const std::uint8_t* V = img.value.ptr<std::uint8_t>(v);
    for (int u = u0; u <= u1; ++u) {
      const std::uint8_t s = S[u];
      w.sat[t.sat_bin[s]] += 1.0f;
      w.sat_sum += s;
      w.sat_sq_sum += s * s;
      if (s >= min_sat && V[u] >= min_val) {
        const std::uint8_t h = H[u];
        w.hue[t.hue_bin[h]] += 1.0f;
        w.cos_sum += t.hue_cos[h];
        w.sin_sum += t.hue_sin[h];
        w.chromatic += 1.0f;
      }
    }
  }
  w.pixels = (u1 - u0 + 1) * (v1 - v0 + 1);
  return w;
}

/// Circular standard deviation of hue in turns: sqrt(-2 ln R) / 2π.
float circularStdTurns(const WindowStats& w) {
  if (w.chromatic <= 0) return 0.0f;
  const double r = std::hypot(w.cos_sum, w.sin_sum) / w.chromatic;
  const double circular_var = -2.0 * std::log(std::clamp(r, 1e-6, 1.0));
  // Rounding in the sums leaves ~1e-15 for a single hue; one hue quantum (1/256 turn) of
  // spread gives ~1e-4, so anything below 1e-10 is a flat hue.
  if (circular_var < 1e-10) return 0.0f;
  return static_cast<float>(std::sqrt(circular_var) / (2 * kPi));
}

void writeWindow(const WindowStats& w, Eigen::Index row, FeatureMatrix& full) {
  const float inv_pixels = 1.0f / static_cast<float>(w.pixels);
  for (int b = 0; b < kBins; ++b) {
    full(row, kHueHist + b) = w.hue[b] * inv_pixels;
    full(row, kSatHist + b) = w.sat[b] * inv_pixels;
  }
  full(row, kHueStd) = circularStdTurns(w);
  // n² var = n Σs² - (Σs)², exact in integers; bytes → [0,1] by / 255.
  const std::int64_t n = w.pixels;
  const double n2_var = static_cast<double>(n * w.sat_sq_sum - w.sat_sum * w.sat_sum);
  full(row, kSatStd) = static_cast<float>(std::sqrt(std::max(0.0, n2_var)) / (static_cast<double>(n) * 255.0));
}

/// Pools OpenCV's 4×4×8 SIFT layout (index (row·4 + col)·8 + orientation) into 2×2×8, then
/// L2-normalises. A zero descriptor (flat patch) stays zero.
void pooledSift(const float* sift128, float* out32) {
  static_assert(kDescriptorDims == 32, "pooling writes 2x2 cells x 8 orientations");
  std::fill(out32, out32 + 32, 0.0f);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      for (int o = 0; o < 8; ++o) out32[((r / 2) * 2 + c / 2) * 8 + o] += sift128[(r * 4 + c) * 8 + o];
  float norm = 0;
  for (int k = 0; k < 32; ++k) norm += out32[k] * out32[k];
  if (norm > 0) {
    const float inv = 1.0f / std::sqrt(norm);
    for (int k = 0; k < 32; ++k) out32[k] *= inv;
  }
}

void siftDescriptors(const AppearanceImage& img, const std::vector<Eigen::Vector2f>& uv_px, const std::vector<float>& depth_m,
                     const AppearanceOptions& o, FeatureMatrix& full) {
  std::vector<cv::KeyPoint> keypoints;
  keypoints.reserve(uv_px.size());
  for (std::size_t i = 0; i < uv_px.size(); ++i) {
    const float depth = depth_m.empty() ? -1.0f : depth_m[i];
    // angle 0: upright descriptors; the camera is gravity-aligned on a road vehicle.
    keypoints.emplace_back(cv::Point2f(uv_px[i].x(), uv_px[i].y()), descriptorSizePx(depth, o), 0.0f, 0.0f,
                           /*octave=*/0, /*class_id=*/static_cast<int>(i));
  }
  if (keypoints.empty()) return;
  cv::Mat descriptors;
  cv::SIFT::create()->compute(img.gray, keypoints, descriptors);
  for (int k = 0; k < descriptors.rows; ++k) {
    const auto row = static_cast<Eigen::Index>(keypoints[static_cast<std::size_t>(k)].class_id);
    pooledSift(descriptors.ptr<float>(k), &full(row, kDescriptor));
  }
}

/// Square window [u0, u1) × [v0, v1) of a point's descriptor, unclipped [px].
struct DescriptorWindow {
  int u0, v0, u1, v1;
};

DescriptorWindow descriptorWindow(const Eigen::Vector2f& uv, float depth, const AppearanceOptions& o) {
  const int half = std::max(1, static_cast<int>(std::lround(3.0f * descriptorSizePx(depth, o))));  // 6 × size wide
  const int cu = static_cast<int>(std::lround(uv.x())), cv_ = static_cast<int>(std::lround(uv.y()));
  return {cu - half, cv_ - half, cu + half, cv_ + half};
}

/// Per (gx, gy) ∈ [−255, 255]² of central differences: the two orientation bins a gradient
/// votes for and its integer weights (magnitude × 8, split linearly by angle), built once, so
/// the per-pixel loop does no trigonometry.
struct GradientTable {
  static constexpr int kRange = 511;
  std::vector<std::uint32_t> weights;  // w0 | w1 << 16
  std::vector<std::uint8_t> bin;       // b0; the other bin is (b0 + 1) mod 8
  GradientTable() : weights(static_cast<std::size_t>(kRange) * kRange), bin(weights.size()) {
    for (int gx = -255; gx <= 255; ++gx)
      for (int gy = -255; gy <= 255; ++gy) {
        const std::size_t at = static_cast<std::size_t>(gx + 255) * kRange + static_cast<std::size_t>(gy + 255);
        if (gx == 0 && gy == 0) continue;
        const double magnitude = 8.0 * std::sqrt(static_cast<double>(gx * gx + gy * gy));
        double angle = std::atan2(static_cast<double>(gy), static_cast<double>(gx));
        if (angle < 0) angle += 2 * kPi;
        const double position = angle * 8 / (2 * kPi);  // bin centres at integers
        const auto m = static_cast<std::uint32_t>(std::lround(magnitude));
        const auto w1 = std::min(m, static_cast<std::uint32_t>(std::lround(magnitude * (position - std::floor(position)))));
        weights[at] = (m - w1) | (w1 << 16);
        bin[at] = static_cast<std::uint8_t>(static_cast<int>(position) % 8);
      }
  }
};

const GradientTable& gradientTable() {
  static const GradientTable t;
  return t;
}

/// Gradient-orientation histograms (appearance.hpp, kGradientHistogram). Weights are integers
/// (magnitude × 8, split between two bins), summed in uint32 integral images: a window's sum
/// (≤ 192² px × 2,900 < 2³²) comes out exact from wrapped differences.
void gradientHistogramDescriptors(const AppearanceImage& img, const std::vector<Eigen::Vector2f>& uv_px,
                                  const std::vector<float>& depth_m, const AppearanceOptions& o, FeatureMatrix& full) {
  constexpr int kOrientations = 8;
  if (uv_px.empty()) return;
  const int W = img.width(), H = img.height();
  std::vector<DescriptorWindow> windows(uv_px.size());
  // The region every window reaches, clipped to the image.
  int ru0 = W, rv0 = H, ru1 = 0, rv1 = 0;
  for (std::size_t i = 0; i < uv_px.size(); ++i) {
    windows[i] = descriptorWindow(uv_px[i], depth_m.empty() ? -1.0f : depth_m[i], o);
    ru0 = std::min(ru0, windows[i].u0);
    rv0 = std::min(rv0, windows[i].v0);
    ru1 = std::max(ru1, windows[i].u1);
    rv1 = std::max(rv1, windows[i].v1);
  }
  ru0 = std::clamp(ru0, 0, W);
  rv0 = std::clamp(rv0, 0, H);
  ru1 = std::clamp(ru1, 0, W);
  rv1 = std::clamp(rv1, 0, H);
  const int rw = ru1 - ru0, rh = rv1 - rv0;
  if (rw <= 0 || rh <= 0) return;
  // integral[(v + 1) · (rw + 1) + (u + 1)][bin] = Σ over [ru0, ru0 + u] × [rv0, rv0 + v] of the weights.
  const std::size_t stride = static_cast<std::size_t>(rw + 1) * kOrientations;
  // Every cell is written below except the zero border (row 0, column 0): no fill of the rest.
  const auto integral = std::make_unique_for_overwrite<std::uint32_t[]>(static_cast<std::size_t>(rh + 1) * stride);
  std::fill_n(integral.get(), stride, 0u);
  std::array<std::uint32_t, kOrientations> row_sum{};
  const GradientTable& table = gradientTable();
  for (int v = 0; v < rh; ++v) {
    const int y = rv0 + v;
    const std::uint8_t* row = img.gray.ptr<std::uint8_t>(y);
    const std::uint8_t* up = img.gray.ptr<std::uint8_t>(std::max(0, y - 1));
    const std::uint8_t* down = img.gray.ptr<std::uint8_t>(std::min(H - 1, y + 1));
    row_sum.fill(0u);
    std::uint32_t* out = integral.get() + static_cast<std::size_t>(v + 1) * stride;
    const std::uint32_t* above = out - stride;
    std::fill_n(out, kOrientations, 0u);
    for (int u = 0; u < rw; ++u) {
      const int x = ru0 + u;
      const int gx = static_cast<int>(row[std::min(W - 1, x + 1)]) - static_cast<int>(row[std::max(0, x - 1)]);
      const int gy = static_cast<int>(down[x]) - static_cast<int>(up[x]);
      const std::size_t at = static_cast<std::size_t>(gx + 255) * GradientTable::kRange + static_cast<std::size_t>(gy + 255);
      const std::uint32_t w = table.weights[at];
      const std::uint8_t b0 = table.bin[at];
      row_sum[b0] += w & 0xFFFFu;
      row_sum[(b0 + 1u) & 7u] += w >> 16;
      std::uint32_t* cell = out + static_cast<std::size_t>(u + 1) * kOrientations;
      const std::uint32_t* cell_above = above + static_cast<std::size_t>(u + 1) * kOrientations;
      for (int b = 0; b < kOrientations; ++b) cell[b] = cell_above[b] + row_sum[static_cast<std::size_t>(b)];
    }
  }
  // Box sums over [a0, a1) × [b0, b1) in region coordinates (clipped), wrapped arithmetic.
  auto box = [&](int a0, int b0, int a1, int b1, int bin) -> std::uint32_t {
    a0 = std::clamp(a0 - ru0, 0, rw);
    a1 = std::clamp(a1 - ru0, 0, rw);
    b0 = std::clamp(b0 - rv0, 0, rh);
    b1 = std::clamp(b1 - rv0, 0, rh);
    if (a1 <= a0 || b1 <= b0) return 0u;
    const auto at = [&](int a, int b) { return integral[static_cast<std::size_t>(b) * stride + static_cast<std::size_t>(a) * kOrientations + static_cast<std::size_t>(bin)]; };
    return at(a1, b1) - at(a0, b1) - at(a1, b0) + at(a0, b0);
  };
  std::array<float, kDescriptorDims> d{};
  for (std::size_t i = 0; i < uv_px.size(); ++i) {
    const DescriptorWindow& w = windows[i];
    const int um = (w.u0 + w.u1) / 2, vm = (w.v0 + w.v1) / 2;
    const std::array<int, 3> us{w.u0, um, w.u1}, vs{w.v0, vm, w.v1};
    float norm = 0;
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c)
        for (int b = 0; b < kOrientations; ++b) {
          const float value = static_cast<float>(box(us[static_cast<std::size_t>(c)], vs[static_cast<std::size_t>(r)],
                                                     us[static_cast<std::size_t>(c + 1)], vs[static_cast<std::size_t>(r + 1)], b));
          d[static_cast<std::size_t>((r * 2 + c) * kOrientations + b)] = value;
          norm += value * value;
        }
    if (norm <= 0) continue;  // flat patch: stays zero
    // L2-normalise, clip at 0.2 (SIFT's damping of single strong edges), renormalise.
    float inv = 1.0f / std::sqrt(norm), norm2 = 0;
    for (float& v : d) {
      v = std::min(v * inv, 0.2f);
      norm2 += v * v;
    }
    inv = 1.0f / std::sqrt(norm2);
    const auto row = static_cast<Eigen::Index>(i);
    for (int k = 0; k < kDescriptorDims; ++k) full(row, kDescriptor + k) = d[static_cast<std::size_t>(k)] * inv;
  }
}

}  // namespace

bool AppearanceOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (window_px < 1 || window_px % 2 == 0) return fail("window_px must be a positive odd number");
  if (!(min_saturation >= 0 && min_saturation <= 1)) return fail("min_saturation must be in [0,1]");
  if (!(min_value >= 0 && min_value <= 1)) return fail("min_value must be in [0,1]");
  if (!(std::isfinite(descriptor_patch_m) && descriptor_patch_m > 0)) return fail("descriptor_patch_m must be positive");
  if (!(std::isfinite(focal_px) && focal_px > 0)) return fail("focal_px must be positive");
  if (!(std::isfinite(default_depth_m) && default_depth_m > 0)) return fail("default_depth_m must be positive");
  if (!(min_descriptor_size_px > 0 && max_descriptor_size_px >= min_descriptor_size_px &&
        std::isfinite(max_descriptor_size_px)))
    return fail("descriptor size range must satisfy 0 < min_descriptor_size_px <= max_descriptor_size_px");
  return true;
}

AppearanceImage prepareAppearanceImage(const cv::Mat& image_bgr) {
  if (image_bgr.empty()) throw Error(ErrorKind::kInvalidArgument, "image_bgr", "image is empty");
  if (image_bgr.type() != CV_8UC3)
    throw Error(ErrorKind::kInvalidArgument, "image_bgr", "expected an 8-bit 3-channel BGR image");
  AppearanceImage img;
  cv::Mat hsv;
  cv::cvtColor(image_bgr, hsv, cv::COLOR_BGR2HSV_FULL);
  std::array<cv::Mat, 3> planes;
  cv::split(hsv, planes.data());
  img.hue = planes[0];
  img.saturation = planes[1];
  img.value = planes[2];
  cv::cvtColor(image_bgr, img.gray, cv::COLOR_BGR2GRAY);
  return img;
}

float descriptorSizePx(float depth_m, const AppearanceOptions& o) {
  const double depth = depth_m > 0 && std::isfinite(depth_m) ? depth_m : o.default_depth_m;
  // OpenCV's SIFT descriptor spans 4 bins × 3 · (size / 2) = 6 × size pixels, so a patch of
  // descriptor_patch_m projecting to focal · patch / depth pixels needs size = that / 6.
  const double size = o.focal_px * o.descriptor_patch_m / depth / 6.0;
  return static_cast<float>(std::clamp(size, o.min_descriptor_size_px, o.max_descriptor_size_px));
}

void computeAppearanceFeatures(const AppearanceImage& image, const std::vector<Eigen::Vector2f>& uv_px,
                               const std::vector<float>& depth_m, const AppearanceOptions& options,
                               FeatureMatrix& full) {
  assert(full.rows() == static_cast<Eigen::Index>(uv_px.size()) && full.cols() == kFullDims);
  assert(depth_m.empty() || depth_m.size() == uv_px.size());
  assert(options.isValid());
  const int half = options.window_px / 2;
  const auto min_sat = static_cast<std::uint8_t>(std::ceil(options.min_saturation * 255.0f));
  const auto min_val = static_cast<std::uint8_t>(std::ceil(options.min_value * 255.0f));
  const float inv_w = 1.0f / static_cast<float>(image.width());
  const float inv_h = 1.0f / static_cast<float>(image.height());
  for (std::size_t i = 0; i < uv_px.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    const Eigen::Vector2f& uv = uv_px[i];
    const int cu = std::clamp(static_cast<int>(std::lround(uv.x())), 0, image.width() - 1);
    const int cv_ = std::clamp(static_cast<int>(std::lround(uv.y())), 0, image.height() - 1);
    full(row, kImageX) = std::clamp((uv.x() + 0.5f) * inv_w, 0.0f, 1.0f);
    full(row, kImageY) = std::clamp((uv.y() + 0.5f) * inv_h, 0.0f, 1.0f);
    writeWindow(accumulateWindow(image, cu, cv_, half, min_sat, min_val), row, full);
  }
  full.block(0, kDescriptor, full.rows(), kDescriptorDims).setZero();
  if (options.descriptor == TextureDescriptor::kSift) siftDescriptors(image, uv_px, depth_m, options, full);
  if (options.descriptor == TextureDescriptor::kGradientHistogram) gradientHistogramDescriptors(image, uv_px, depth_m, options, full);
}

void computeAppearanceFeatures(const cv::Mat& image_bgr, const std::vector<Eigen::Vector2f>& uv_px,
                               const std::vector<float>& depth_m, const AppearanceOptions& options,
                               FeatureMatrix& full) {
  computeAppearanceFeatures(prepareAppearanceImage(image_bgr), uv_px, depth_m, options, full);
}

}  // namespace semmap

#include "pipeline/segmentation.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/segmentation.hpp>

#include "pipeline/error.hpp"
#include "pipeline/fh_segmentation.hpp"

namespace semmap {

bool SegmentationOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(std::isfinite(sigma) && sigma >= 0)) return fail("sigma must be >= 0");
  if (!(std::isfinite(k) && k > 0)) return fail("k must be positive");
  if (min_size_px < 1) return fail("min_size_px must be at least 1");
  if (!(std::isfinite(scale) && scale > 0 && scale <= 1)) return fail("scale must be in (0,1]");
  return true;
}

std::int32_t ImageSegmentation::segmentAt(const Eigen::Vector2f& uv_px) const {
  // Pixel centres: full-resolution u maps to (u - origin + ½)·scale - ½ in the label image.
  const auto toLabel = [&](float x, int origin, int size) {
    const int i = static_cast<int>(std::lround((x - origin + 0.5) * scale - 0.5));
    return std::clamp(i, 0, size - 1);
  };
  return labels.at<std::int32_t>(toLabel(uv_px.y(), origin_px.y, labels.rows),
                                 toLabel(uv_px.x(), origin_px.x, labels.cols));
}

ImageSegmentation segmentImage(const cv::Mat& image_bgr, const SegmentationOptions& options, const cv::Rect& roi_px) {
  if (image_bgr.empty()) throw Error(ErrorKind::kInvalidArgument, "image_bgr", "image is empty");
  if (image_bgr.type() != CV_8UC3)
    throw Error(ErrorKind::kInvalidArgument, "image_bgr", "expected an 8-bit 3-channel BGR image");
  const cv::Rect whole(0, 0, image_bgr.cols, image_bgr.rows);
  cv::Rect region = roi_px & whole;
  if (region.empty()) region = whole;  // no (or no valid) region: the whole image
  const cv::Mat full = image_bgr(region);
  cv::Mat input = full;
  if (options.scale < 1.0) {
    // INTER_AREA averages the pixels each output pixel covers: no aliasing of fine texture.
    const cv::Size size(std::max(1, static_cast<int>(std::lround(full.cols * options.scale))),
                        std::max(1, static_cast<int>(std::lround(full.rows * options.scale))));
    cv::resize(full, input, size, 0, 0, cv::INTER_AREA);
  }
  ImageSegmentation out;
  if (options.implementation == SegmentationOptions::Implementation::kSemmap) {
    out.labels = segmentFh(input, {options.sigma, options.k, options.min_size_px}, &out.num_segments);
  } else {
    auto fh = cv::ximgproc::segmentation::createGraphSegmentation(options.sigma, static_cast<float>(options.k),
                                                                   options.min_size_px);
    fh->processImage(input, out.labels);
    double max_label = -1;
    cv::minMaxLoc(out.labels, nullptr, &max_label);
    out.num_segments = static_cast<int>(max_label) + 1;
  }
  out.scale = static_cast<double>(input.cols) / full.cols;
  out.origin_px = region.tl();
  return out;
}

}  // namespace semmap

#include "pipeline/fh_segmentation.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

#include "pipeline/error.hpp"
#include "pipeline/radix_sort.hpp"

namespace semmap {
namespace {

/// An edge of the 4-connected grid: id = 2·pixel + direction (0 = to the right, 1 = down), so
/// that an edge needs no storage beyond its sort key.
struct GridEdges {
  /// (float bits of the weight) << 32 | id, sorted ascending: non-negative IEEE floats order
  /// like their bit patterns, so this is the order of the weights, ties in raster order.
  std::vector<std::uint64_t> sorted;
  int cols = 0;

  int from(std::uint64_t e) const { return static_cast<int>((e & 0xffffffffu) >> 1); }
  int to(std::uint64_t e) const { return from(e) + ((e & 1u) ? cols : 1); }
  float weight(std::uint64_t e) const { return std::bit_cast<float>(static_cast<std::uint32_t>(e >> 32)); }
};

/// The image as float, smoothed as OpenCV's GraphSegmentation smooths it.
cv::Mat smoothed(const cv::Mat& image, double sigma) {
  cv::Mat f;
  image.convertTo(f, CV_MAKETYPE(CV_32F, image.channels()));
  if (sigma > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), sigma, sigma);
  return f;
}

template <int C>
float distance(const float* a, const float* b) {
  float s = 0;
  for (int c = 0; c < C; ++c) s += (a[c] - b[c]) * (a[c] - b[c]);
  return std::sqrt(s);
}

template <int C>
void collectEdges(const cv::Mat& f, std::vector<std::uint64_t>& out) {
  const auto key = [](float w, std::uint32_t id) {
    return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(w)) << 32) | id;
  };
  out.clear();
  out.reserve(2 * static_cast<std::size_t>(f.rows) * f.cols);
  for (int i = 0; i < f.rows; ++i) {
    const float* row = f.ptr<float>(i);
    const float* below = i + 1 < f.rows ? f.ptr<float>(i + 1) : nullptr;
    for (int j = 0; j < f.cols; ++j) {
      const auto id = 2u * static_cast<std::uint32_t>(i * f.cols + j);
      if (j + 1 < f.cols) out.push_back(key(distance<C>(row + C * j, row + C * (j + 1)), id));
      if (below) out.push_back(key(distance<C>(row + C * j, below + C * j), id + 1));
    }
  }
}

/// Union–find over pixels with sizes; the larger set's root survives (as OpenCV's PointSet).
class Forest {
 public:
  explicit Forest(int n) : parent_(n), size_(n, 1) {
    for (int i = 0; i < n; ++i) parent_[i] = i;
  }
  int find(int p) {
    while (parent_[p] != p) {
      parent_[p] = parent_[parent_[p]];  // path halving
      p = parent_[p];
    }
    return p;
  }
  int size(int root) const { return size_[root]; }
  /// Joins two roots; returns the surviving root.
  int join(int a, int b) {
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
    return a;
  }

 private:
  std::vector<int> parent_;
  std::vector<int> size_;
};

}  // namespace

cv::Mat segmentFh(const cv::Mat& image, const FhParams& params, int* num_segments) {
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_8UC3))
    throw Error(ErrorKind::kInvalidArgument, "image", "expected a non-empty CV_8UC1 or CV_8UC3 image");
  if (image.total() >= (std::size_t{1} << 30))
    throw Error(ErrorKind::kInvalidArgument, "image", "image too large for edge ids (2^30 pixels or more)");
  if (!(std::isfinite(params.sigma) && params.sigma >= 0) || !(std::isfinite(params.k) && params.k > 0) ||
      params.min_size_px < 1)
    throw Error(ErrorKind::kInvalidArgument, "params", "need sigma >= 0, k > 0, min_size_px >= 1");

  const cv::Mat f = smoothed(image, params.sigma);
  GridEdges edges;
  edges.cols = f.cols;
  if (f.channels() == 3)
    collectEdges<3>(f, edges.sorted);
  else
    collectEdges<1>(f, edges.sorted);
  radixSort(edges.sorted, [](std::uint64_t e) { return e >> 32; }, 32);  // by weight, ties in id order

  // FH's merge predicate: join when the edge is no heavier than either component's internal
  // difference plus k/|C| (τ starts at k: a single pixel's internal difference is 0).
  const int n = f.rows * f.cols;
  const auto k = static_cast<float>(params.k);
  Forest forest(n);
  std::vector<float> threshold(n, k);
  for (const std::uint64_t e : edges.sorted) {
    const int a = forest.find(edges.from(e));
    const int b = forest.find(edges.to(e));
    if (a == b) continue;
    const float w = edges.weight(e);
    if (w <= threshold[a] && w <= threshold[b]) {
      const int r = forest.join(a, b);
      threshold[r] = w + k / static_cast<float>(forest.size(r));
    }
  }
  // Segments below min_size_px merge along their lightest edges, in the same order.
  for (const std::uint64_t e : edges.sorted) {
    const int a = forest.find(edges.from(e));
    const int b = forest.find(edges.to(e));
    if (a != b && (forest.size(a) < params.min_size_px || forest.size(b) < params.min_size_px)) forest.join(a, b);
  }

  cv::Mat labels(f.rows, f.cols, CV_32S);
  std::vector<int> label_of_root(n, -1);
  int next = 0;
  auto* out = labels.ptr<std::int32_t>(0);  // freshly allocated: continuous
  for (int p = 0; p < n; ++p) {
    int& l = label_of_root[forest.find(p)];
    if (l < 0) l = next++;
    out[p] = l;
  }
  if (num_segments) *num_segments = next;
  return labels;
}

}  // namespace semmap

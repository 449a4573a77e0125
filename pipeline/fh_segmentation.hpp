#pragma once
// Felzenszwalb & Huttenlocher's graph segmentation ("Efficient graph-based image segmentation",
// IJCV 2004), written for speed: the same graph, edge weights, merge predicate, small-segment
// pass and label numbering as OpenCV ximgproc's GraphSegmentation, with the edges sorted by a
// radix sort of their weights' bits instead of std::sort, each undirected edge stored once
// instead of twice, and path-compressed union–find. Only the order among edges of exactly equal
// weight can differ from OpenCV's (its std::sort is not stable), so the partitions agree but for
// a few boundary pixels (tests/pipeline/fh_segmentation_test.cpp measures it on real images).
#include <opencv2/core.hpp>

namespace semmap {

struct FhParams {
  double sigma = 0.5;   ///< Gaussian pre-smoothing [px]; 0 = none
  double k = 300.0;     ///< merge threshold scale: τ(C) = k / |C|
  int min_size_px = 50; ///< segments smaller than this merge into a neighbour (≥ 1)
};

/// Segments an 8-bit image with 1 or 3 channels on its 4-connected pixel grid (edge weight =
/// Euclidean distance of the smoothed pixel values). Returns CV_32S labels 0..n-1, numbered in
/// raster order of first appearance, and sets *num_segments to n.
/// Throws Error(kInvalidArgument, "image") when the image is empty or not CV_8UC1 / CV_8UC3,
/// or when it has 2^30 pixels or more; Error(kInvalidArgument, "params") for a negative
/// sigma, k ≤ 0 or min_size_px < 1.
cv::Mat segmentFh(const cv::Mat& image, const FhParams& params, int* num_segments);

}  // namespace semmap

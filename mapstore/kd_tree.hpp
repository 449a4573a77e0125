#pragma once
// A static 3-D KD-tree over float points (implicit, median splits, built once): k-nearest
// with a distance bound and a filter, and radius search. Used per tile and per class for
// "nearest pavement" queries; rebuilt when the tile changes.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

namespace semmap {

class KdTree3f {
 public:
  KdTree3f() = default;
  /// Builds over `points` (copied). O(n log n).
  explicit KdTree3f(std::vector<Eigen::Vector3f> points);

  std::size_t size() const { return points_.size(); }
  bool empty() const { return points_.empty(); }

  /// Up to k points nearest to q within max_distance, nearest first, as (original index,
  /// squared distance). `accept` (may be empty) filters candidates by original index.
  std::vector<std::pair<std::uint32_t, float>> nearest(const Eigen::Vector3f& q, std::size_t k, float max_distance,
                                                      const std::function<bool(std::uint32_t)>& accept = {}) const;
  /// Every point within `radius` of q: calls visit(original index, squared distance).
  void radius(const Eigen::Vector3f& q, float radius, const std::function<void(std::uint32_t, float)>& visit) const;

  std::size_t memoryBytes() const {
    return points_.capacity() * sizeof(Eigen::Vector3f) + original_.capacity() * 4;
  }

 private:
  std::vector<Eigen::Vector3f> points_;  // permuted into implicit-tree order
  std::vector<std::uint32_t> original_;  // slot → original index
  void build(std::uint32_t lo, std::uint32_t hi, int depth);
};

}  // namespace semmap

#include "mapstore/kd_tree.hpp"

#include <algorithm>
#include <queue>

namespace semmap {
namespace {

/// The split axis of a subtree [lo, hi) at `depth`: cycling x, y, z keeps build O(n log n)
/// and the layout implicit (no node array): the median of [lo, hi) is the node.
int axisAt(int depth) { return depth % 3; }

struct Search {
  const std::vector<Eigen::Vector3f>& pts;
  const std::vector<std::uint32_t>& original;
  Eigen::Vector3f q;
  std::size_t k;
  float max_d2;
  const std::function<bool(std::uint32_t)>& accept;
  std::priority_queue<std::pair<float, std::uint32_t>> best;  // max-heap of (d², original)

  float bound() const { return best.size() < k ? max_d2 : best.top().first; }

  void visit(std::uint32_t lo, std::uint32_t hi, int depth) {
    if (lo >= hi) return;
    const std::uint32_t mid = lo + (hi - lo) / 2;
    const Eigen::Vector3f& p = pts[mid];
    const float d2 = (p - q).squaredNorm();
    if (d2 <= bound() && (!accept || accept(original[mid]))) {
      best.emplace(d2, original[mid]);
      if (best.size() > k) best.pop();
    }
    const int a = axisAt(depth);
    const float diff = q[a] - p[a];
    const bool left_first = diff < 0;
    if (left_first) visit(lo, mid, depth + 1); else visit(mid + 1, hi, depth + 1);
    if (diff * diff <= bound()) {
      if (left_first) visit(mid + 1, hi, depth + 1); else visit(lo, mid, depth + 1);
    }
  }
};

}  // namespace

KdTree3f::KdTree3f(std::vector<Eigen::Vector3f> points) : points_(std::move(points)) {
  original_.resize(points_.size());
  for (std::uint32_t i = 0; i < original_.size(); ++i) original_[i] = i;
  build(0, static_cast<std::uint32_t>(points_.size()), 0);
  std::vector<Eigen::Vector3f> permuted(points_.size());
  for (std::uint32_t s = 0; s < original_.size(); ++s) permuted[s] = points_[original_[s]];
  points_ = std::move(permuted);
}

void KdTree3f::build(std::uint32_t lo, std::uint32_t hi, int depth) {
  if (hi - lo <= 1) return;
  const std::uint32_t mid = lo + (hi - lo) / 2;
  const int a = axisAt(depth);
  std::nth_element(original_.begin() + lo, original_.begin() + mid, original_.begin() + hi,
                   [&](std::uint32_t x, std::uint32_t y) { return points_[x][a] < points_[y][a]; });
  build(lo, mid, depth + 1);
  build(mid + 1, hi, depth + 1);
}

std::vector<std::pair<std::uint32_t, float>> KdTree3f::nearest(const Eigen::Vector3f& q, std::size_t k,
                                                              float max_distance,
                                                              const std::function<bool(std::uint32_t)>& accept) const {
  std::vector<std::pair<std::uint32_t, float>> out;
  if (k == 0 || points_.empty()) return out;
  Search s{points_, original_, q, k, max_distance * max_distance, accept, {}};
  s.visit(0, static_cast<std::uint32_t>(points_.size()), 0);
  out.resize(s.best.size());
  for (std::size_t i = out.size(); i-- > 0; s.best.pop()) out[i] = {s.best.top().second, s.best.top().first};
  return out;
}

void KdTree3f::radius(const Eigen::Vector3f& q, float r, const std::function<void(std::uint32_t, float)>& visit) const {
  const float r2 = r * r;
  struct Range {
    std::uint32_t lo, hi;
    int depth;
  };
  std::vector<Range> todo{{0, static_cast<std::uint32_t>(points_.size()), 0}};
  while (!todo.empty()) {
    const Range rg = todo.back();
    todo.pop_back();
    if (rg.lo >= rg.hi) continue;
    const std::uint32_t mid = rg.lo + (rg.hi - rg.lo) / 2;
    const Eigen::Vector3f& p = points_[mid];
    const float d2 = (p - q).squaredNorm();
    if (d2 <= r2) visit(original_[mid], d2);
    const int a = axisAt(rg.depth);
    const float diff = q[a] - p[a];
    if (diff <= r) todo.push_back({rg.lo, mid, rg.depth + 1});
    if (diff >= -r) todo.push_back({mid + 1, rg.hi, rg.depth + 1});
  }
}

}  // namespace semmap

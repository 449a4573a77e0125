#include "mapstore/regions.hpp"

#include <algorithm>
#include <map>
#include <set>
#include <unordered_map>
#include <unordered_set>

namespace semmap {
namespace {

std::uint64_t key(const Eigen::Vector2i& v) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(v.x())) << 32) | static_cast<std::uint32_t>(v.y());
}

/// Direction index 0 east, 1 north, 2 west, 3 south.
int dirOf(const Eigen::Vector2i& d) { return d.x() > 0 ? 0 : d.y() > 0 ? 1 : d.x() < 0 ? 2 : 3; }

bool inside(const std::vector<Eigen::Vector2i>& ring, const Eigen::Vector2d& p) {
  bool in = false;
  for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    const Eigen::Vector2d a = ring[i].cast<double>(), b = ring[j].cast<double>();
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      in = !in;
  }
  return in;
}

}  // namespace

double signedArea(const std::vector<Eigen::Vector2i>& ring) {
  double a = 0;
  for (std::size_t i = 0; i + 1 < ring.size(); ++i)
    a += double(ring[i].x()) * ring[i + 1].y() - double(ring[i + 1].x()) * ring[i].y();
  return a / 2;
}

std::vector<CellPolygon> traceRegions(const std::vector<Eigen::Vector2i>& cells) {
  std::unordered_set<std::uint64_t> filled;
  for (const auto& c : cells) filled.insert(key(c));
  auto has = [&](int i, int j) { return filled.count(key({i, j})) > 0; };
  // Boundary edges, oriented with the filled cell on the left; keyed by start vertex.
  std::unordered_map<std::uint64_t, std::vector<Eigen::Vector2i>> out_edges;  // start → ends
  auto add = [&](Eigen::Vector2i a, Eigen::Vector2i b) {
    out_edges[key(a)].push_back(b);
  };
  std::set<std::pair<int, int>> unique_cells;
  for (const auto& c : cells) unique_cells.insert({c.x(), c.y()});
  for (const auto& [i, j] : unique_cells) {
    if (!has(i, j - 1)) add({i, j}, {i + 1, j});
    if (!has(i + 1, j)) add({i + 1, j}, {i + 1, j + 1});
    if (!has(i, j + 1)) add({i + 1, j + 1}, {i, j + 1});
    if (!has(i - 1, j)) add({i, j + 1}, {i, j});
  }
  // Walk rings. At a vertex with two ways on (cells touching at a corner) take the left-most
  // turn, which keeps the two cells in separate rings.
  std::vector<std::vector<Eigen::Vector2i>> rings;
  std::vector<std::pair<std::uint64_t, Eigen::Vector2i>> starts;
  for (const auto& [k, ends] : out_edges)
    for (const auto& e : ends) starts.emplace_back(k, e);
  std::sort(starts.begin(), starts.end(), [](const auto& a, const auto& b) {
    return a.first < b.first || (a.first == b.first && key(a.second) < key(b.second));
  });
  auto takeEdge = [&](std::uint64_t from, const Eigen::Vector2i& to) {
    auto& v = out_edges[from];
    auto it = std::find(v.begin(), v.end(), to);
    if (it == v.end()) return false;
    v.erase(it);
    return true;
  };
  for (const auto& [k0, first_end] : starts) {
    if (!takeEdge(k0, first_end)) continue;
    const Eigen::Vector2i start(static_cast<int>(static_cast<std::int32_t>(k0 >> 32)),
                                static_cast<int>(static_cast<std::int32_t>(k0 & 0xFFFFFFFF)));
    std::vector<Eigen::Vector2i> ring{start, first_end};
    Eigen::Vector2i prev = start, cur = first_end;
    while (cur != start) {
      auto& options = out_edges[key(cur)];
      if (options.empty()) break;  // cannot happen for a closed boundary; guard anyway
      const int in_dir = dirOf(cur - prev);
      std::size_t pick = 0;
      int best_rank = 99;
      for (std::size_t o = 0; o < options.size(); ++o) {
        const int turn = (dirOf(options[o] - cur) - in_dir + 4) % 4;  // 1 left, 0 straight, 3 right
        const int rank = turn == 1 ? 0 : turn == 0 ? 1 : 2;
        if (rank < best_rank) {
          best_rank = rank;
          pick = o;
        }
      }
      const Eigen::Vector2i next = options[pick];
      options.erase(options.begin() + static_cast<std::ptrdiff_t>(pick));
      // Drop collinear vertices: a straight run of cell edges is one polygon edge.
      if (dirOf(next - cur) == dirOf(cur - prev)) {
        ring.back() = next;
      } else {
        ring.push_back(next);
      }
      prev = cur;
      cur = next;
    }
    if (ring.size() > 4 && dirOf(ring[1] - ring[0]) == dirOf(ring.back() - ring[ring.size() - 2])) {
      // The start vertex sat in the middle of a straight run: rotate it away.
      ring.erase(ring.begin());
      ring.back() = ring.front();
    }
    if (ring.front() != ring.back()) ring.push_back(ring.front());
    rings.push_back(std::move(ring));
  }
  // Outer rings (counter-clockwise) own the holes (clockwise) that lie inside them.
  std::vector<CellPolygon> polygons;
  std::vector<double> areas;
  for (const auto& r : rings)
    if (signedArea(r) > 0) {
      polygons.push_back({{r}});
      areas.push_back(signedArea(r));
    }
  for (const auto& r : rings) {
    if (signedArea(r) >= 0) continue;
    // A point just inside the filled side of the hole's first edge (filled is on the left).
    const Eigen::Vector2d a = r[0].cast<double>(), b = r[1].cast<double>();
    const Eigen::Vector2d dir = (b - a).normalized();
    const Eigen::Vector2d probe = (a + b) / 2 + 0.25 * Eigen::Vector2d(-dir.y(), dir.x());
    int owner = -1;
    for (std::size_t p = 0; p < polygons.size(); ++p)
      if (inside(polygons[p].rings[0], probe) && (owner < 0 || areas[p] < areas[std::size_t(owner)])) owner = int(p);
    if (owner >= 0) polygons[std::size_t(owner)].rings.push_back(r);
  }
  return polygons;
}

}  // namespace semmap

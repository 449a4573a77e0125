#include "mapstore/frame_voxels.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <unordered_set>

#include "mapstore/fusion.hpp"
#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr std::uint32_t kMagic = 0x56464d53;  // "SMFV"
// Version 2 ends with the CRC-32 of every byte before it (a flipped bit is a clear error, not a
// phantom voxel); version 1 (no checksum) is still read.
constexpr std::uint8_t kVersion = 2;
constexpr std::size_t kChecksumBytes = 4;
constexpr std::size_t kHeaderBytes = 4 + 1 + 1 + 2 + 24 + 4 + 12 + 4;
constexpr std::size_t kVoxelBytes = 6 + 1 + 6;

/// Keeps the three most probable leaves of a mean posterior, quantised to 1/255.
void quantiseTop3(std::span<const float> mean, VoxelObservation& v) {
  std::array<std::uint8_t, kMaxMapClasses> order{};
  for (std::size_t c = 0; c < mean.size(); ++c) order[c] = static_cast<std::uint8_t>(c);
  const std::size_t keep = std::min<std::size_t>(3, mean.size());
  std::partial_sort(order.begin(), order.begin() + keep, order.begin() + mean.size(),
                    [&](std::uint8_t a, std::uint8_t b) { return mean[a] > mean[b] || (mean[a] == mean[b] && a < b); });
  for (std::size_t i = 0; i < keep; ++i) {
    v.cls[i] = order[i];
    v.prob[i] = static_cast<std::uint8_t>(std::lround(std::clamp(mean[order[i]], 0.0f, 1.0f) * 255.0f));
  }
}

class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : out_(out) {}
  template <typename T>
  void put(T v) {
    const std::size_t at = out_.size();
    out_.resize(at + sizeof(T));
    std::memcpy(out_.data() + at, &v, sizeof(T));
  }

 private:
  std::vector<std::uint8_t>& out_;
};

class Reader {
 public:
  Reader(std::span<const std::uint8_t> in, const std::string& where) : in_(in), where_(where) {}
  template <typename T>
  T get() {
    if (pos_ + sizeof(T) > in_.size()) throw Error(ErrorKind::kCorrupt, where_, "frame record truncated");
    T v;
    std::memcpy(&v, in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::size_t remaining() const { return in_.size() - pos_; }

 private:
  std::span<const std::uint8_t> in_;
  const std::string& where_;
  std::size_t pos_ = 0;
};

}  // namespace

void VoxelObservation::posterior(std::span<float> out) const {
  const std::size_t k = out.size();
  double kept = 0;
  std::size_t kept_classes = 0;
  for (int i = 0; i < 3; ++i)
    if (cls[i] < k) {
      kept += prob[i] / 255.0;
      ++kept_classes;
    }
  const float rest = k > kept_classes ? static_cast<float>(std::max(0.0, 1.0 - kept) / double(k - kept_classes)) : 0.0f;
  std::fill(out.begin(), out.end(), rest);
  for (int i = 0; i < 3; ++i)
    if (cls[i] < k) out[cls[i]] = prob[i] / 255.0f;
}

FrameVoxels aggregateScan(const LabelledScan& scan, const Eigen::Isometry3d& T_map_lidar, const VoxelGrid& grid,
                          std::size_t num_classes, const AggregateOptions& options) {
  const std::size_t n = static_cast<std::size_t>(scan.points_lidar.rows());
  if (num_classes < 1 || num_classes > kMaxMapClasses)
    throw Error(ErrorKind::kUnsupported, "classes", "a map holds 1.." + std::to_string(kMaxMapClasses) + " leaf classes");
  if (scan.class_id.size() != n || static_cast<std::size_t>(scan.posterior.rows()) != n)
    throw Error(ErrorKind::kInvalidArgument, "scan " + scan.frame_id,
                "points, class ids and posterior rows differ in number");
  if (n > 0 && static_cast<std::size_t>(scan.posterior.cols()) != num_classes)
    throw Error(ErrorKind::kInvalidArgument, "scan " + scan.frame_id + " posterior",
                "has " + std::to_string(scan.posterior.cols()) + " columns, the map has " +
                    std::to_string(num_classes) + " leaf classes");
  if (!(options.max_range_m > options.min_range_m && options.min_range_m >= 0))
    throw Error(ErrorKind::kInvalidArgument, "max_range_m", "must exceed min_range_m >= 0");
  if (options.max_range_m / grid.resolution_m() >= 32000.0)
    throw Error(ErrorKind::kInvalidArgument, "max_range_m", "too long for the voxel size (32000 voxels at most)");

  FrameVoxels frame;
  frame.sensor_enu = T_map_lidar.translation();
  frame.ray_cast = options.ray_cast;
  frame.max_range_m = static_cast<float>(options.max_range_m);

  // Voxel code of every usable point, then one pass over the points grouped by code (a sort
  // instead of a hash map: the voxels come out in the order the record needs anyway).
  struct Keyed {
    std::uint64_t code;
    std::uint32_t point;
    bool operator<(const Keyed& o) const { return code < o.code || (code == o.code && point < o.point); }
  };
  std::vector<Keyed> keyed;
  keyed.reserve(n);
  const double min_r2 = options.min_range_m * options.min_range_m, max_r2 = options.max_range_m * options.max_range_m;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p_lidar = scan.points_lidar.row(static_cast<Eigen::Index>(i)).head<3>().cast<double>();
    const double r2 = p_lidar.squaredNorm();
    if (!(r2 >= min_r2 && r2 <= max_r2)) continue;
    if (!scan.posterior.row(static_cast<Eigen::Index>(i)).allFinite()) continue;
    VoxelIndex g;
    if (!grid.indexOf(T_map_lidar * p_lidar, &g)) continue;
    keyed.push_back({VoxelGrid::pack(g), static_cast<std::uint32_t>(i)});
  }
  std::sort(keyed.begin(), keyed.end());
  frame.points_used = keyed.size();
  std::vector<float> mean(num_classes);
  for (std::size_t a = 0; a < keyed.size();) {
    std::size_t b = a;
    std::fill(mean.begin(), mean.end(), 0.0f);
    for (; b < keyed.size() && keyed[b].code == keyed[a].code; ++b)
      for (std::size_t c = 0; c < num_classes; ++c)
        mean[c] += scan.posterior(static_cast<Eigen::Index>(keyed[b].point), static_cast<Eigen::Index>(c));
    const auto count = static_cast<std::uint32_t>(b - a);
    for (float& m : mean) m /= float(count);
    VoxelObservation v;
    v.index = VoxelGrid::unpack(keyed[a].code);
    v.points = static_cast<std::uint8_t>(std::min<std::uint32_t>(count, 255));
    quantiseTop3(mean, v);
    frame.voxels.push_back(v);
    a = b;
  }
  return frame;
}

std::vector<std::uint8_t> encode(const FrameVoxels& frame) {
  std::vector<std::uint8_t> out;
  out.reserve(kHeaderBytes + frame.voxels.size() * kVoxelBytes);
  Writer w(out);
  w.put(kMagic);
  w.put(kVersion);
  w.put<std::uint8_t>(frame.ray_cast ? 1 : 0);
  w.put<std::uint16_t>(0);
  for (int a = 0; a < 3; ++a) w.put(frame.sensor_enu[a]);
  w.put(frame.max_range_m);
  // Voxels are stored relative to a reference voxel so that int16 offsets suffice.
  const VoxelIndex ref = frame.voxels.empty() ? VoxelIndex::Zero() : frame.voxels.front().index;
  for (int a = 0; a < 3; ++a) w.put<std::int32_t>(ref[a]);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(frame.voxels.size()));
  for (const auto& v : frame.voxels) {
    for (int a = 0; a < 3; ++a) {
      const int d = v.index[a] - ref[a];
      if (d < -32768 || d > 32767)
        throw Error(ErrorKind::kInvalidArgument, "frame", "voxels span more than 32767 voxels");
      w.put<std::int16_t>(static_cast<std::int16_t>(d));
    }
    w.put(v.points);
    for (int i = 0; i < 3; ++i) {
      w.put(v.cls[i]);
      w.put(v.prob[i]);
    }
  }
  w.put<std::uint32_t>(crc32(out));
  return out;
}

FrameVoxels decode(std::span<const std::uint8_t> blob, const std::string& where) {
  std::span<const std::uint8_t> body = blob;
  {
    Reader head(blob, where);
    if (head.get<std::uint32_t>() != kMagic) throw Error(ErrorKind::kCorrupt, where, "not a semmap frame record");
    const auto version = head.get<std::uint8_t>();
    if (version != 1 && version != kVersion)
      throw Error(ErrorKind::kUnsupported, where, "frame record version " + std::to_string(version));
    if (version >= 2) {
      if (blob.size() < kHeaderBytes + kChecksumBytes)
        throw Error(ErrorKind::kCorrupt, where, "frame record truncated (" + std::to_string(blob.size()) + " bytes)");
      body = blob.first(blob.size() - kChecksumBytes);
      Reader tail(blob.last(kChecksumBytes), where);
      if (tail.get<std::uint32_t>() != crc32(body))
        throw Error(ErrorKind::kCorrupt, where, "frame record checksum mismatch (the stored frame is damaged)");
    }
  }
  Reader r(body, where);
  r.get<std::uint32_t>();
  r.get<std::uint8_t>();
  FrameVoxels f;
  f.ray_cast = r.get<std::uint8_t>() != 0;
  r.get<std::uint16_t>();
  for (int a = 0; a < 3; ++a) f.sensor_enu[a] = r.get<double>();
  f.max_range_m = r.get<float>();
  VoxelIndex ref;
  for (int a = 0; a < 3; ++a) ref[a] = r.get<std::int32_t>();
  const auto count = r.get<std::uint32_t>();
  if (!f.sensor_enu.allFinite() || !std::isfinite(f.max_range_m) || r.remaining() != std::size_t(count) * kVoxelBytes)
    throw Error(ErrorKind::kCorrupt, where, "frame record header and size disagree");
  // Every voxel inside the map's lattice (VoxelGrid), computed without overflow: a damaged
  // reference voxel must not wrap around into another part of the map.
  const auto inLattice = [](std::int64_t g, int axis) {
    const std::int64_t bound = axis < 2 ? VoxelGrid::kMaxXY : VoxelGrid::kMaxZ;
    return g >= -bound && g <= bound;
  };
  f.voxels.resize(count);
  for (auto& v : f.voxels) {
    for (int a = 0; a < 3; ++a) {
      const std::int64_t g = std::int64_t{ref[a]} + r.get<std::int16_t>();
      if (!inLattice(g, a)) throw Error(ErrorKind::kCorrupt, where, "frame record holds a voxel outside the map's lattice");
      v.index[a] = static_cast<int>(g);
    }
    v.points = r.get<std::uint8_t>();
    for (int i = 0; i < 3; ++i) {
      v.cls[i] = r.get<std::uint8_t>();
      v.prob[i] = r.get<std::uint8_t>();
    }
  }
  return f;
}

std::vector<std::uint64_t> freeVoxels(const FrameVoxels& frame, double resolution_m) {
  std::vector<std::uint64_t> free;
  if (!frame.ray_cast || frame.voxels.empty()) return free;
  // A ray is as long as the frame's range at most (aggregateScan drops points beyond it): a
  // stored frame whose sensor or voxels say otherwise is damaged, and its rays, thousands of km
  // long, would take hours to walk.
  const double reach = static_cast<double>(frame.max_range_m) + 2.0 * resolution_m;
  if (!(frame.max_range_m > 0 && frame.max_range_m <= kMaxRayRangeM) || !frame.sensor_enu.allFinite())
    throw Error(ErrorKind::kCorrupt, "frame record", "ray-cast frame with an impossible range or sensor position");
  for (const auto& v : frame.voxels)
    if (((v.index.cast<double>().array() + 0.5).matrix() * resolution_m - frame.sensor_enu).norm() > reach)
      throw Error(ErrorKind::kCorrupt, "frame record", "ray-cast frame with a voxel beyond its range");
  std::unordered_set<std::uint64_t> occupied;
  occupied.reserve(frame.voxels.size() * 2);
  for (const auto& v : frame.voxels) occupied.insert(VoxelGrid::pack(v.index));
  std::unordered_set<std::uint64_t> seen;
  seen.reserve(frame.voxels.size() * 64);
  const Eigen::Vector3d start = frame.sensor_enu / resolution_m;  // in voxel units
  const VoxelIndex start_voxel = start.array().floor().cast<int>();
  for (const auto& v : frame.voxels) {
    // Amanatides & Woo: step through the voxels the segment start → endpoint centre crosses.
    const Eigen::Vector3d end = v.index.cast<double>().array() + 0.5;
    const Eigen::Vector3d d = end - start;
    VoxelIndex cur = start_voxel, step;
    Eigen::Vector3d t_max, t_delta;
    for (int a = 0; a < 3; ++a) {
      step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
      if (step[a] == 0) {
        t_max[a] = t_delta[a] = std::numeric_limits<double>::infinity();
      } else {
        const double boundary = step[a] > 0 ? std::floor(start[a]) + 1.0 : std::floor(start[a]);
        t_max[a] = (boundary - start[a]) / d[a];
        t_delta[a] = 1.0 / std::abs(d[a]);
      }
    }
    const int max_steps = (v.index - start_voxel).cwiseAbs().sum() + 3;
    for (int s = 0; s < max_steps && cur != v.index; ++s) {
      const std::uint64_t code = VoxelGrid::pack(cur);
      if (!occupied.count(code)) seen.insert(code);
      int a = 0;
      if (t_max[1] < t_max[a]) a = 1;
      if (t_max[2] < t_max[a]) a = 2;
      cur[a] += step[a];
      t_max[a] += t_delta[a];
    }
  }
  free.assign(seen.begin(), seen.end());
  std::sort(free.begin(), free.end());
  return free;
}

std::vector<TileTouch> touchedTiles(const FrameVoxels& frame, std::span<const std::uint64_t> free_voxels,
                                    const VoxelGrid& grid) {
  std::map<TileKey, Eigen::AlignedBox3d> boxes;
  const Eigen::Vector3d half = Eigen::Vector3d::Constant(grid.resolution_m() / 2);
  auto add = [&](const VoxelIndex& g) {
    const Eigen::Vector3d c = grid.centre(g);
    auto& box = boxes[grid.tileOf(g)];
    box.extend(c - half);
    box.extend(c + half);
  };
  for (const auto& v : frame.voxels) add(v.index);
  for (std::uint64_t code : free_voxels) add(VoxelGrid::unpack(code));
  std::vector<TileTouch> out;
  out.reserve(boxes.size());
  for (const auto& [key, box] : boxes) out.push_back({key, box});
  return out;
}

}  // namespace semmap

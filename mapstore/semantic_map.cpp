// SemanticMap implementation: tile cache (LRU under a memory budget), the single-writer /
// many-reader protocol, and the queries. Design notes in docs/map.md.
#include "mapstore/semantic_map.hpp"

#include <algorithm>
#include <atomic>
#include <bitset>
#include <chrono>
#include <cmath>
#include <ctime>
#include <list>
#include <mutex>
#include <shared_mutex>
#include <sstream>
#include <unordered_map>

#include "mapstore/frame_voxels.hpp"
#include "mapstore/georef.hpp"
#include "mapstore/store.hpp"
#include "mapstore/tile.hpp"
#include "pipeline/error.hpp"

namespace semmap {

bool MapOptions::isValid(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (!origin.isValid()) return fail("origin: not a valid WGS84 position");
  if (!(resolution_m >= 0.005 && resolution_m <= 10.0)) return fail("resolution_m: must be in [0.005, 10]");
  const double n = tile_size_m / resolution_m;
  if (!(std::isfinite(n) && n >= 1 && n <= 32768 && std::abs(n - std::round(n)) < 1e-6))
    return fail("tile_size_m: must be a whole multiple of resolution_m, at most 32768 voxels");
  if (memory_budget_bytes == 0) return fail("memory_budget_bytes: must be positive");
  if (flush_every_frames == 0) return fail("flush_every_frames: must be positive");
  std::string f;
  if (!fusion.isValid(&f)) return fail("fusion." + f);
  return true;
}

namespace {

using LeafMask = std::bitset<kMaxMapClasses>;

std::string nowUtc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

double confidenceOf(const ClassBelief& b, const LeafMask& mask, std::size_t num_classes) {
  std::array<double, kMaxMapClasses> q{};
  b.probabilities(std::span<double>(q.data(), num_classes));
  double sum = 0;
  for (std::size_t c = 0; c < num_classes; ++c)
    if (mask[c]) sum += q[c];
  return sum;
}

Eigen::AlignedBox3d everywhere() {
  return Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-1e12), Eigen::Vector3d::Constant(1e12));
}

void requireFinite(const Eigen::Vector3d& p, const char* field) {
  if (!p.allFinite()) throw Error(ErrorKind::kInvalidArgument, field, "must be finite");
}

/// A shared mutex that lets a waiting writer in: glibc's rwlock prefers readers, so a steady
/// stream of queries would starve ingest. The writer holds `gate_` while it waits; new readers
/// pass the gate first, so they queue behind it and the current readers drain.
class WriterPriorityMutex {
 public:
  void lock() {
    std::lock_guard g(gate_);
    rw_.lock();
  }
  void unlock() { rw_.unlock(); }
  void lock_shared() {
    { std::lock_guard g(gate_); }
    rw_.lock_shared();
  }
  void unlock_shared() { rw_.unlock_shared(); }

 private:
  std::mutex gate_;
  std::shared_mutex rw_;
};

class SemanticMapImpl final : public SemanticMap {
 public:
  SemanticMapImpl(const std::string& path, const MapOptions& options, const ClassSet& classes);
  ~SemanticMapImpl() override;

  std::int64_t beginRun(const std::string& source, const std::string& model) override;
  bool integrate(std::int64_t run_id, const LabelledScan& scan, const Pose& pose,
                 const IntegrateOptions& options) override;
  void removeRun(std::int64_t run_id) override;
  void flush() override;

  MapInfo info() const override;
  bool hasFrame(std::int64_t run_id, std::int64_t stamp_ns) const override;
  std::string integrityCheck() const override;
  const ClassSet& classes() const override { return classes_; }
  std::vector<VoxelHit> nearest(const NearestQuery& q) const override;
  std::vector<VoxelHit> box(const BoxQuery& q) const override;
  PlaceDescription describe(const Eigen::Vector3d& at_enu, double radius_m) const override {
    return describe(at_enu, radius_m, DescribeOptions{});
  }
  PlaceDescription describe(const Eigen::Vector3d& at_enu, double radius_m,
                            const DescribeOptions& options) const override;
  std::optional<VoxelHit> voxelAt(const Eigen::Vector3d& enu) const override;
  void forEachVoxel(const Eigen::AlignedBox3d& box_enu, const std::function<void(const MapVoxel&)>& visit) const override;
  Costmap costmap(const CostmapRequest& request) const override;

  Eigen::Vector3d toEnu(const GeoPoint& p) const override { return geo_->toEnu(p); }
  GeoPoint toWgs84(const Eigen::Vector3d& enu) const override { return geo_->toWgs84(enu); }

 private:
  struct CacheEntry {
    std::shared_ptr<Tile> tile;
    std::list<TileKey>::iterator lru;
    std::size_t bytes = 0;
  };

  std::unique_ptr<MapStore> store_;
  MapOptions options_;
  ClassSet classes_;
  std::size_t num_classes_;
  std::unique_ptr<GeoFrame> geo_;
  VoxelGrid grid_;
  FusionParams fusion_;

  // Lock order: writer_mutex_ → state_mutex_ → load_mutex_ → reader_db_mutex_ → cache_mutex_.
  std::mutex writer_mutex_;                 // one writer at a time
  mutable WriterPriorityMutex state_mutex_;  // exclusive while tiles change; shared per query
  mutable std::mutex load_mutex_;           // one tile load at a time (no double loads)
  mutable std::mutex reader_db_mutex_;      // the store's reader connection
  mutable std::mutex cache_mutex_;          // cache_, lru_, cached_bytes_
  mutable std::unordered_map<TileKey, CacheEntry, TileKeyHash> cache_;
  mutable std::list<TileKey> lru_;          // most recently used first
  mutable std::size_t cached_bytes_ = 0;
  std::atomic<std::int64_t> applied_seq_{0};  // every frame up to here is in the cached tiles
  std::size_t frames_since_flush_ = 0;

  std::shared_ptr<Tile> cachedTile(const TileKey& key) const;
  /// The tile (loaded and brought up to applied_seq_ if needed); null when the map has none.
  /// `writer`: called by the writer under the exclusive lock (may flush tiles it evicts).
  std::shared_ptr<Tile> tile(const TileKey& key, bool writer = false) const;
  void recordSize(const TileKey& key) const;
  /// Evicts least recently used tiles until under budget (never `keep`). A writer flushes a
  /// changed tile first; a reader may drop it (the store's frames rebuild it on next load).
  void enforceBudget(const TileKey* keep, bool writer) const;
  void flushLocked();
  void flushTile(Tile& t);
  std::vector<StoredTile> tilesIn(const Eigen::AlignedBox3d& box) const {
    std::lock_guard db(reader_db_mutex_);
    return store_->tilesIn(box);
  }
  LeafMask maskOf(ClassId node) const;
  VoxelHit hitOf(const VoxelIndex& index, const ClassBelief& belief, const LeafMask& mask, double distance) const;
};

StoredMeta metaFor(const MapOptions& o, const ClassSet& classes) {
  StoredMeta m;
  m.origin = o.origin;
  m.resolution_m = o.resolution_m;
  m.tile_size_m = o.tile_size_m;
  std::ostringstream cs;
  classes.write(cs);
  m.class_set_text = cs.str();
  m.model_id = o.model_id;
  m.fusion = o.fusion;
  m.created_utc = nowUtc();
  return m;
}

ClassSet parseClasses(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  return ClassSet::parse(in, where);
}

MapOptions storedOptions(const MapStore& store, MapOptions o) {
  o.origin = store.meta().origin;
  o.resolution_m = store.meta().resolution_m;
  o.tile_size_m = store.meta().tile_size_m;
  o.model_id = store.meta().model_id;
  o.fusion = store.meta().fusion;
  return o;
}

SemanticMapImpl::SemanticMapImpl(const std::string& path, const MapOptions& options, const ClassSet& classes)
    : store_([&] {
        const StoredMeta create = metaFor(options, classes);
        std::string why;
        const bool can_create = options.create_if_missing && options.isValid(&why);
        try {
          return std::make_unique<MapStore>(path, can_create ? &create : nullptr);
        } catch (const Error& e) {
          if (!options.create_if_missing) throw;
          if (!can_create && (e.kind() == ErrorKind::kNotFound || e.kind() == ErrorKind::kInvalidArgument))
            throw Error(ErrorKind::kInvalidArgument, path, "cannot create the map: " + why);
          throw;
        }
      }()),
      options_(storedOptions(*store_, options)),
      classes_(parseClasses(store_->meta().class_set_text, path + " meta class_set")),
      num_classes_(classes_.numLeaves()),
      geo_(std::make_unique<GeoFrame>(options_.origin)),
      grid_(options_.resolution_m, options_.tile_size_m),
      fusion_(options_.fusion) {
  if (num_classes_ < 1 || num_classes_ > kMaxMapClasses)
    throw Error(ErrorKind::kUnsupported, path, "class set has " + std::to_string(num_classes_) + " leaves, a map holds 1.." +
                                                   std::to_string(kMaxMapClasses));
  std::string why;
  if (options.memory_budget_bytes == 0 || options.flush_every_frames == 0)
    throw Error(ErrorKind::kInvalidArgument, "memory_budget_bytes / flush_every_frames", "must be positive");
  applied_seq_ = store_->maxFrameSeq();
}

SemanticMapImpl::~SemanticMapImpl() {
  try {
    flush();
  } catch (const Error&) {
    // Frames are durable; an unwritten tile is rebuilt from them on the next open.
  }
}

std::int64_t SemanticMapImpl::beginRun(const std::string& source, const std::string& model) {
  std::lock_guard w(writer_mutex_);
  return store_->findOrCreateRun(source, model, nowUtc());
}

bool SemanticMapImpl::integrate(std::int64_t run_id, const LabelledScan& scan, const Pose& pose,
                                const IntegrateOptions& options) {
  std::lock_guard w(writer_mutex_);
  if (!store_->runExists(run_id))
    throw Error(ErrorKind::kNotFound, "run " + std::to_string(run_id), "no such run (call beginRun first)");
  if (!pose.T_world_lidar.matrix().allFinite())
    throw Error(ErrorKind::kInvalidArgument, "pose.T_world_lidar", "not finite");
  const Eigen::Isometry3d T_map_lidar = geo_->T_map_lidar(pose);
  const FrameVoxels frame = aggregateScan(scan, T_map_lidar, grid_, num_classes_,
                                          {options.min_range_m, options.max_range_m, options.ray_cast_free_space});
  const std::vector<std::uint64_t> free = freeVoxels(frame, grid_.resolution_m());
  const std::vector<TileTouch> touches = touchedTiles(frame, free, grid_);
  const std::vector<std::uint8_t> blob = encode(frame);
  const auto seq = store_->commitFrame(run_id, scan.stamp_ns, scan.frame_id, pose.source,
                                       static_cast<std::int64_t>(frame.points_used), blob, touches);
  if (!seq) return false;

  // Committed: now make it visible, all tiles at once, under the exclusive lock.
  // Load every touched tile first (each brought up to the previous frame), then apply: a tile
  // evicted while another loads is rebuilt later from the frames, this one included.
  std::unique_lock state(state_mutex_);
  std::vector<std::shared_ptr<Tile>> targets;
  for (const TileTouch& t : touches) {
    targets.push_back(tile(t.key, /*writer=*/true));
    if (!targets.back()) throw Error(ErrorKind::kInternal, store_->path(), "tile committed but not found");
  }
  for (const auto& t : targets) t->apply(frame, free, fusion_, num_classes_, *seq);
  applied_seq_ = *seq;
  for (const TileTouch& t : touches) recordSize(t.key);
  if (++frames_since_flush_ >= options_.flush_every_frames) flushLocked();
  enforceBudget(nullptr, /*writer=*/true);
  return true;
}

void SemanticMapImpl::removeRun(std::int64_t run_id) {
  std::lock_guard w(writer_mutex_);
  const std::vector<TileKey> reset = store_->removeRun(run_id);
  std::unique_lock state(state_mutex_);
  {
    std::lock_guard c(cache_mutex_);
    for (const TileKey& k : reset) {
      auto it = cache_.find(k);
      if (it == cache_.end()) continue;
      cached_bytes_ -= it->second.bytes;
      lru_.erase(it->second.lru);
      cache_.erase(it);
    }
  }
  // Rebuild eagerly from the remaining frames so the store holds materialised tiles again.
  for (const TileKey& k : reset) {
    if (auto t = tile(k, /*writer=*/true)) {
      flushTile(*t);
      recordSize(k);
      enforceBudget(&k, true);
    }
  }
}

void SemanticMapImpl::flush() {
  std::lock_guard w(writer_mutex_);
  std::unique_lock state(state_mutex_);
  flushLocked();
}

void SemanticMapImpl::flushLocked() {
  std::vector<std::shared_ptr<Tile>> dirty;
  {
    std::lock_guard c(cache_mutex_);
    for (auto& [k, e] : cache_)
      if (e.tile->dirty()) dirty.push_back(e.tile);
  }
  for (auto& t : dirty) flushTile(*t);
  frames_since_flush_ = 0;
}

void SemanticMapImpl::flushTile(Tile& t) {
  if (!t.dirty()) return;
  const auto blob = t.serialise();
  store_->writeTile(t.id(), applied_seq_, blob, t.statsBlob(classes_));
  t.markClean();
}

std::shared_ptr<Tile> SemanticMapImpl::cachedTile(const TileKey& key) const {
  std::lock_guard c(cache_mutex_);
  auto it = cache_.find(key);
  if (it == cache_.end()) return nullptr;
  lru_.splice(lru_.begin(), lru_, it->second.lru);
  return it->second.tile;
}

std::shared_ptr<Tile> SemanticMapImpl::tile(const TileKey& key, bool writer) const {
  if (auto t = cachedTile(key)) return t;
  std::lock_guard load(load_mutex_);
  if (auto t = cachedTile(key)) return t;
  std::vector<StoredFrame> replay;
  std::optional<StoredTile> row;
  {
    std::lock_guard db(reader_db_mutex_);
    row = store_->loadTile(key, applied_seq_, &replay);
  }
  if (!row) return nullptr;
  const std::string where = store_->path() + " tile (" + std::to_string(key.tx) + "," + std::to_string(key.ty) + ")";
  auto t = std::make_shared<Tile>(row->id, key, grid_);
  t->restore(row->tree, where);
  t->setAppliedSeq(row->applied_seq);
  for (const StoredFrame& f : replay) {
    const FrameVoxels frame = decode(f.voxels, where + " frame " + std::to_string(f.seq));
    t->apply(frame, freeVoxels(frame, grid_.resolution_m()), fusion_, num_classes_, f.seq);
  }
  {
    std::lock_guard c(cache_mutex_);
    lru_.push_front(key);
    cache_[key] = CacheEntry{t, lru_.begin(), 0};
  }
  recordSize(key);
  enforceBudget(&key, writer);
  return t;
}

void SemanticMapImpl::recordSize(const TileKey& key) const {
  std::shared_ptr<Tile> t;
  {
    std::lock_guard c(cache_mutex_);
    auto it = cache_.find(key);
    if (it == cache_.end()) return;
    t = it->second.tile;
  }
  const std::size_t bytes = t->memoryBytes();
  std::lock_guard c(cache_mutex_);
  auto it = cache_.find(key);
  if (it == cache_.end()) return;
  cached_bytes_ = cached_bytes_ - it->second.bytes + bytes;
  it->second.bytes = bytes;
}

void SemanticMapImpl::enforceBudget(const TileKey* keep, bool writer) const {
  for (;;) {
    std::shared_ptr<Tile> victim;
    {
      std::lock_guard c(cache_mutex_);
      if (cached_bytes_ <= options_.memory_budget_bytes || cache_.size() <= 1) return;
      auto it = std::prev(lru_.end());
      if (keep && *it == *keep) {
        if (it == lru_.begin()) return;
        it = std::prev(it);
      }
      auto entry = cache_.find(*it);
      victim = entry->second.tile;
      if (!writer || !victim->dirty()) {
        cached_bytes_ -= entry->second.bytes;
        lru_.erase(entry->second.lru);
        cache_.erase(entry);
        continue;
      }
    }
    // Only the writer reaches here, holding the exclusive state lock: write, then drop.
    const_cast<SemanticMapImpl*>(this)->flushTile(*victim);
  }
}

LeafMask SemanticMapImpl::maskOf(ClassId node) const {
  if (!classes_.contains(node))
    throw Error(ErrorKind::kInvalidArgument, "class", "unknown class id " + std::to_string(node.value) +
                                                          " (valid: " + classes_.namesList() + ")");
  LeafMask m;
  for (std::size_t c = 0; c < num_classes_; ++c) m[c] = classes_.covers(node, ClassId(static_cast<std::uint8_t>(c)));
  return m;
}

VoxelHit SemanticMapImpl::hitOf(const VoxelIndex& index, const ClassBelief& belief, const LeafMask& mask,
                                double distance) const {
  VoxelHit h;
  h.enu = grid_.centre(index);
  h.wgs84 = geo_->toWgs84(h.enu);
  h.cls = specificClass(belief, classes_);
  h.confidence = static_cast<float>(confidenceOf(belief, mask, num_classes_));
  h.observations = belief.observations;
  h.distance_m = distance;
  return h;
}

std::vector<VoxelHit> SemanticMapImpl::nearest(const NearestQuery& q) const {
  requireFinite(q.at_enu, "at");
  if (q.k < 1 || q.k > 1000) throw Error(ErrorKind::kInvalidArgument, "k", "must be in 1..1000");
  if (!(q.max_distance_m > 0 && q.max_distance_m <= 100000))
    throw Error(ErrorKind::kInvalidArgument, "max_distance_m", "must be in (0, 100000]");
  if (!(q.min_confidence >= 0 && q.min_confidence <= 1))
    throw Error(ErrorKind::kInvalidArgument, "min_confidence", "must be in [0, 1]");
  const LeafMask mask = maskOf(q.cls);
  std::shared_lock state(state_mutex_);
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(q.max_distance_m);
  std::vector<std::pair<double, StoredTile>> tiles;
  for (auto& t : tilesIn(Eigen::AlignedBox3d(q.at_enu - r, q.at_enu + r)))
    tiles.emplace_back(t.bounds_enu.exteriorDistance(q.at_enu), std::move(t));
  std::sort(tiles.begin(), tiles.end(), [](const auto& a, const auto& b) { return a.first < b.first; });

  struct Candidate {
    double d;
    IndexedVoxel v;
  };
  std::vector<Candidate> best;  // sorted, at most k
  const auto k = static_cast<std::size_t>(q.k);
  for (const auto& [tile_distance, row] : tiles) {
    const double bound = best.size() < k ? q.max_distance_m : best.back().d;
    if (tile_distance > bound) break;
    const auto t = tile(row.key);
    if (!t) continue;
    const auto idx = t->index(num_classes_);
    const Eigen::Vector3f local = (q.at_enu - t->origin()).cast<float>();
    for (std::size_t c = 0; c < num_classes_; ++c) {
      if (!mask[c] || idx->trees[c].empty()) continue;
      const auto& voxels = idx->voxels[c];
      std::function<bool(std::uint32_t)> accept;
      if (q.min_confidence > 0)
        accept = [&](std::uint32_t i) { return confidenceOf(voxels[i].belief(), mask, num_classes_) >= q.min_confidence; };
      const double bound_now = best.size() < k ? q.max_distance_m : best.back().d;
      for (const auto& [i, d2] : idx->trees[c].nearest(local, k, static_cast<float>(bound_now), accept)) {
        // Distances in double from the exact voxel centre (the KD-tree's float is only a filter).
        const double d = (grid_.centre(voxels[i].index) - q.at_enu).norm();
        if (d > q.max_distance_m) continue;
        best.push_back({d, voxels[i]});
      }
      std::sort(best.begin(), best.end(), [](const Candidate& a, const Candidate& b) {
        return a.d < b.d || (a.d == b.d && VoxelGrid::pack(a.v.index) < VoxelGrid::pack(b.v.index));
      });
      if (best.size() > k) best.resize(k);
    }
  }
  std::vector<VoxelHit> hits;
  hits.reserve(best.size());
  for (const auto& c : best) hits.push_back(hitOf(c.v.index, c.v.belief(), mask, c.d));
  return hits;
}

void SemanticMapImpl::forEachVoxel(const Eigen::AlignedBox3d& box_enu,
                                   const std::function<void(const MapVoxel&)>& visit) const {
  const Eigen::AlignedBox3d box = box_enu.isEmpty() ? everywhere() : box_enu;
  std::shared_lock state(state_mutex_);
  auto rows = tilesIn(box);
  std::sort(rows.begin(), rows.end(), [](const StoredTile& a, const StoredTile& b) { return a.key < b.key; });
  for (const auto& row : rows) {
    const auto t = tile(row.key);
    if (!t) continue;
    const auto idx = t->index(num_classes_);
    for (const auto& voxels : idx->voxels)
      for (const auto& v : voxels) {
        const Eigen::Vector3d c = grid_.centre(v.index);
        if (box.contains(c)) visit(MapVoxel{v.index, c, v.belief(), v.occupancy()});
      }
  }
}

std::vector<VoxelHit> SemanticMapImpl::box(const BoxQuery& q) const {
  if (q.box_enu.isEmpty() || !q.box_enu.min().allFinite() || !q.box_enu.max().allFinite())
    throw Error(ErrorKind::kInvalidArgument, "box", "must be a finite, non-empty box");
  if (q.limit == 0 || q.limit > 1000000) throw Error(ErrorKind::kInvalidArgument, "limit", "must be in 1..1000000");
  std::optional<LeafMask> mask;
  if (q.cls) mask = maskOf(*q.cls);
  std::vector<std::pair<std::uint64_t, MapVoxel>> found;
  forEachVoxel(q.box_enu, [&](const MapVoxel& v) {
    const ClassId best = v.belief.best();
    if (mask && !(*mask)[best.value]) return;
    const LeafMask own = mask ? *mask : maskOf(specificClass(v.belief, classes_));
    if (confidenceOf(v.belief, own, num_classes_) < q.min_confidence) return;
    found.emplace_back(VoxelGrid::pack(v.index), v);
  });
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<VoxelHit> hits;
  for (std::size_t i = q.offset; i < found.size() && hits.size() < q.limit; ++i) {
    const MapVoxel& v = found[i].second;
    const LeafMask own = mask ? *mask : maskOf(specificClass(v.belief, classes_));
    hits.push_back(hitOf(v.index, v.belief, own, 0.0));
  }
  return hits;
}

PlaceDescription SemanticMapImpl::describe(const Eigen::Vector3d& at, double radius_m,
                                           const DescribeOptions& options) const {
  requireFinite(at, "at");
  if (!(radius_m > 0 && radius_m <= 1000)) throw Error(ErrorKind::kInvalidArgument, "radius_m", "must be in (0, 1000]");
  if (!(options.min_fraction >= 0 && options.min_fraction <= 1) || options.max_classes == 0)
    throw Error(ErrorKind::kInvalidArgument, "min_fraction / max_classes", "must be in [0,1] / positive");
  std::vector<std::int64_t> counts(classes_.size(), 0);  // by the most specific supported class
  {
    std::shared_lock state(state_mutex_);
    const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_m);
    for (const auto& row : tilesIn(Eigen::AlignedBox3d(at - r, at + r))) {
      const auto t = tile(row.key);
      if (!t) continue;
      const auto idx = t->index(num_classes_);
      const Eigen::Vector3f local = (at - t->origin()).cast<float>();
      for (std::size_t c = 0; c < num_classes_; ++c)
        idx->trees[c].radius(local, static_cast<float>(radius_m), [&](std::uint32_t i, float) {
          ++counts[specificClass(idx->voxels[c][i].belief(), classes_).value];
        });
    }
  }
  PlaceDescription d;
  for (auto n : counts) d.voxels += n;
  if (d.voxels == 0) return d;
  for (std::size_t c = 0; c < counts.size(); ++c)
    if (counts[c] > 0) d.fractions.emplace_back(ClassId(static_cast<std::uint8_t>(c)), double(counts[c]) / double(d.voxels));
  std::stable_sort(d.fractions.begin(), d.fractions.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  std::size_t named = 0;
  for (const auto& [c, f] : d.fractions) {
    if (f < options.min_fraction || named == options.max_classes) break;
    d.text += (named++ ? " and " : "") + classes_.info(c).display_name;
  }
  return d;
}

std::optional<VoxelHit> SemanticMapImpl::voxelAt(const Eigen::Vector3d& enu) const {
  VoxelIndex g;
  if (!grid_.indexOf(enu, &g)) return std::nullopt;
  std::shared_lock state(state_mutex_);
  const auto t = tile(grid_.tileOf(g));
  if (!t) return std::nullopt;
  const SemanticOcTreeNode* node = t->tree().search(grid_.localKey(g, t->key()));
  if (!node || !node->belief().observed() || !t->tree().isNodeOccupied(node)) return std::nullopt;
  const LeafMask own = maskOf(specificClass(node->belief(), classes_));
  return hitOf(g, node->belief(), own, (grid_.centre(g) - enu).norm());
}

Costmap SemanticMapImpl::costmap(const CostmapRequest& req) const {
  if (req.box_enu.isEmpty() || !req.box_enu.min().allFinite() || !req.box_enu.max().allFinite())
    throw Error(ErrorKind::kInvalidArgument, "box", "must be a finite, non-empty box");
  if (!(req.resolution_m >= 0.01 && req.resolution_m <= 100))
    throw Error(ErrorKind::kInvalidArgument, "resolution_m", "must be in [0.01, 100]");
  const Eigen::Vector2d size = req.box_enu.sizes();
  const double w = std::ceil(size.x() / req.resolution_m - 1e-9), h = std::ceil(size.y() / req.resolution_m - 1e-9);
  if (w * h > 25e6) throw Error(ErrorKind::kInvalidArgument, "box", "costmap would exceed 25 million cells");
  // Per leaf: the cost of the most specific entry covering it (a leaf entry beats its parent's).
  std::vector<int> leaf_cost(num_classes_, req.unlisted_cost);
  std::vector<int> leaf_depth(num_classes_, -1);
  for (const auto& [cls, cost] : req.class_costs) {
    const LeafMask m = maskOf(cls);
    int depth = 0;
    for (auto p = classes_.info(cls).parent; p; p = classes_.info(*p).parent) ++depth;
    for (std::size_t c = 0; c < num_classes_; ++c)
      if (m[c] && depth >= leaf_depth[c]) {
        leaf_cost[c] = std::min<int>(cost, 254);
        leaf_depth[c] = depth;
      }
  }
  Costmap out;
  out.width = static_cast<int>(std::max(1.0, w));
  out.height = static_cast<int>(std::max(1.0, h));
  out.resolution_m = req.resolution_m;
  out.origin_enu = req.box_enu.min();
  out.cells.assign(std::size_t(out.width) * std::size_t(out.height), req.unknown_cost);
  std::vector<bool> seen(out.cells.size(), false);
  Eigen::AlignedBox3d box3(Eigen::Vector3d(req.box_enu.min().x(), req.box_enu.min().y(), req.z_range_m ? req.z_range_m->first : -1e12),
                           Eigen::Vector3d(req.box_enu.min().x() + out.width * req.resolution_m,
                                           req.box_enu.min().y() + out.height * req.resolution_m,
                                           req.z_range_m ? req.z_range_m->second : 1e12));
  forEachVoxel(box3, [&](const MapVoxel& v) {
    const int i = static_cast<int>(std::floor((v.enu.x() - out.origin_enu.x()) / req.resolution_m));
    const int j = static_cast<int>(std::floor((v.enu.y() - out.origin_enu.y()) / req.resolution_m));
    if (i < 0 || j < 0 || i >= out.width || j >= out.height) return;
    const std::size_t cell = std::size_t(j) * std::size_t(out.width) + std::size_t(i);
    const auto cost = static_cast<std::uint8_t>(leaf_cost[v.belief.best().value]);
    out.cells[cell] = seen[cell] ? std::max(out.cells[cell], cost) : cost;
    seen[cell] = true;
  });
  return out;
}

MapInfo SemanticMapImpl::info() const {
  MapInfo mi;
  mi.origin = options_.origin;
  mi.resolution_m = options_.resolution_m;
  mi.tile_size_m = options_.tile_size_m;
  mi.model_id = options_.model_id;
  mi.schema_version = store_->meta().schema_version;
  std::vector<std::int64_t> counts(classes_.size(), 0);
  std::shared_lock state(state_mutex_);
  std::vector<StoredTile> rows;
  {
    std::lock_guard db(reader_db_mutex_);
    mi.frames = store_->frameCount();
    for (const auto& r : store_->runs()) mi.runs.push_back({r.id, r.source, r.model, r.started_utc, r.frames});
    rows = store_->allTiles();
  }
  for (const auto& row : rows) {
    ++mi.tiles;
    mi.bounds_enu.extend(row.bounds_enu);
    std::vector<std::int64_t> c;
    if (auto t = cachedTile(row.key)) {
      c = t->classCounts(classes_);
    } else if (row.applied_seq >= row.last_frame_seq && !row.stats.empty()) {
      c = Tile::parseStats(row.stats);
    } else if (auto t2 = tile(row.key)) {
      c = t2->classCounts(classes_);
    }
    for (std::size_t i = 0; i < std::min(c.size(), counts.size()); ++i) counts[i] += c[i];
  }
  {
    std::lock_guard c(cache_mutex_);
    mi.loaded_tiles = static_cast<std::int64_t>(cache_.size());
    mi.loaded_bytes = static_cast<std::int64_t>(cached_bytes_);
  }
  for (std::size_t i = 0; i < counts.size(); ++i) {
    mi.class_voxel_counts.emplace_back(classes_.info(ClassId(static_cast<std::uint8_t>(i))).name, counts[i]);
    mi.voxels += counts[i];
  }
  return mi;
}

bool SemanticMapImpl::hasFrame(std::int64_t run_id, std::int64_t stamp_ns) const {
  std::lock_guard db(reader_db_mutex_);
  return store_->hasFrame(run_id, stamp_ns);
}

std::string SemanticMapImpl::integrityCheck() const {
  std::lock_guard db(reader_db_mutex_);
  std::string report;
  store_->integrityOk(&report);
  return report;
}

}  // namespace

std::unique_ptr<SemanticMap> SemanticMap::open(const std::string& path, const MapOptions& options,
                                               const ClassSet& classes) {
  return std::make_unique<SemanticMapImpl>(path, options, classes);
}

}  // namespace semmap

// SemanticMap implementation: tile cache (LRU under a memory budget), the single-writer /
// many-reader protocol, and the queries. Design notes in docs/map.md.
#include "mapstore/semantic_map.hpp"

#include <algorithm>
#include <atomic>
#include <bitset>
#include <chrono>
#include <cmath>
#include <ctime>
#include <deque>
#include <mutex>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "mapstore/frame_voxels.hpp"
#include "pipeline/enu_frame.hpp"
#include "mapstore/store.hpp"
#include "mapstore/tile.hpp"
#include "mapstore/tile_snapshot.hpp"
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
  return sum * evidenceWeight(b);  // = fusedConfidence(b, classes, node) for the node of `mask`
}

Eigen::AlignedBox3d everywhere() {
  return Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-1e12), Eigen::Vector3d::Constant(1e12));
}

void requireFinite(const Eigen::Vector3d& p, const char* field) {
  if (!p.allFinite()) throw Error(ErrorKind::kInvalidArgument, field, "must be finite");
}

/// One tile of the map as readers see it. Immutable once published in a MapView.
struct TileEntry {
  std::int64_t id = 0;               // tiles.id in the store
  Eigen::AlignedBox3d bounds_enu;    // of the voxels frames put in it
  std::uint64_t generation = 0;      // bumped by the writer whenever the tile's content changes
  std::shared_ptr<const TileSnapshot> snapshot;  // null: not in memory (load from the store)
};

/// The map as one query sees it: every frame up to `seq`, no later one (copy-on-write: the
/// writer publishes a new view after each frame; a query keeps the one it started with).
struct MapView {
  std::int64_t seq = 0;
  std::unordered_map<TileKey, TileEntry, TileKeyHash> tiles;
  std::size_t snapshot_bytes = 0;  // memory of the snapshots held
};

/// A tree the writer keeps to apply frames to, and when it last used it.
struct WriterTile {
  std::shared_ptr<Tile> tile;
  std::uint64_t last_used = 0;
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
  std::vector<Eigen::AlignedBox3d> tileBounds() const override;
  bool hasFrame(std::int64_t run_id, std::int64_t stamp_ns) const override;
  std::string integrityCheck() const override;
  const ClassSet& classes() const override { return classes_; }
  std::vector<VoxelHit> nearest(const NearestQuery& q) const override;
  /// nearest() without the patch filter.
  std::vector<VoxelHit> nearestVoxels(const NearestQuery& q) const;
  /// True when the patch of `leaf_bits` classes around `start` covers `need_m2`; `memo` keeps
  /// the verdict of every voxel a search visited (a patch's voxels share it).
  bool patchCovers(const MapView& v, const VoxelIndex& start, std::uint16_t leaf_bits, double need_m2,
                   std::unordered_map<std::uint64_t, bool>& memo) const;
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
  std::unique_ptr<MapStore> store_;
  MapOptions options_;
  ClassSet classes_;
  std::size_t num_classes_;
  std::unique_ptr<EnuFrame> geo_;
  VoxelGrid grid_;
  FusionParams fusion_;

  // Lock order: writer_mutex_ → load_mutex_ → reader_db_mutex_ → view_mutex_. Queries take
  // view_mutex_ only to copy the view pointer; they never wait for a frame being applied.
  std::mutex writer_mutex_;             // one writer at a time; guards writer_tiles_
  mutable std::mutex load_mutex_;       // one cold tile load by readers at a time
  mutable std::mutex reader_db_mutex_;  // the store's reader connection
  mutable std::mutex view_mutex_;       // view_ (the pointer, not what it points to)
  mutable std::shared_ptr<const MapView> view_;
  mutable std::atomic<std::uint64_t> tick_{0};  // LRU clock
  std::unordered_map<TileKey, WriterTile, TileKeyHash> writer_tiles_;
  /// Size of the writer's trees as of the last enforceWriterBudget() (for info(); trees grow
  /// with every frame, so the writer recounts them there rather than keeping a running sum).
  std::atomic<std::size_t> writer_bytes_{0};
  std::size_t frames_since_flush_ = 0;
  mutable std::mutex warnings_mutex_;
  mutable std::deque<std::string> warnings_;  // the latest kMaxWarnings

  static constexpr std::size_t kMaxWarnings = 16;
  /// Damage found and repaired (a tree rebuilt from frames, a frame skipped, bounds reset):
  /// told to options_.on_warning and kept for info().
  void warn(const std::string& message) const {
    {
      std::lock_guard lock(warnings_mutex_);
      warnings_.push_back(message);
      if (warnings_.size() > kMaxWarnings) warnings_.pop_front();
    }
    if (options_.on_warning) options_.on_warning(message);
  }
  /// The bounds a stored tile may have: its x/y square, z within the lattice. Stored bounds
  /// outside it (or not finite) are damage, never trusted.
  Eigen::AlignedBox3d tileExtent(const TileKey& key) const {
    const Eigen::Vector3d o = grid_.tileOrigin(key);
    const double z = static_cast<double>(VoxelGrid::kMaxZ) * grid_.resolution_m();
    return Eigen::AlignedBox3d(Eigen::Vector3d(o.x(), o.y(), -z),
                               Eigen::Vector3d(o.x() + grid_.tile_size_m(), o.y() + grid_.tile_size_m(), z));
  }

  std::shared_ptr<const MapView> view() const {
    std::lock_guard v(view_mutex_);
    return view_;
  }
  /// Budget for the writer's trees: a quarter of the memory budget, at most 64 MiB (a robot
  /// touches the few tiles around it; the rest of the map is held as snapshots).
  std::size_t writerBudget() const { return std::min<std::size_t>(options_.memory_budget_bytes / 4, 64u << 20); }
  /// The snapshot of a tile for a query on view `v`: the published one, or (evicted / not
  /// loaded yet) one built from the store, kept when the writer did not change the tile since.
  std::shared_ptr<const TileSnapshot> snapshotOf(const TileKey& key, const TileEntry& e) const;
  /// A tile's tree from the store: its blob plus the frames after it, up to `up_to_seq`; a
  /// damaged or outdated blob is rebuilt from all its frames. Null when the store has none.
  std::shared_ptr<Tile> loadTree(const TileKey& key, std::int64_t up_to_seq) const;
  /// The writer's tree of a tile (loaded when needed), under writer_mutex_.
  std::shared_ptr<Tile> writerTile(const TileKey& key, std::int64_t up_to_seq);
  /// Drops least recently used trees (writing dirty ones first) until under budget. Trees used
  /// after `pinned_after` (the ones the current frame fused into) are kept above the writer's
  /// share as long as they fit the whole memory budget: the next frame lands on them again, and
  /// they were all in memory while this one was applied, so evicting them lowers no peak; it
  /// only makes the next frame write them back and reload them (on a busy 1 km street the
  /// frame's trees exceed the 64 MiB share; this cost a fifth of the writer's CPU per frame).
  void enforceWriterBudget(std::uint64_t pinned_after = UINT64_MAX);
  /// What the snapshots may use: the budget minus the writer's share (or its trees, when the
  /// current frame's trees exceed that share).
  std::size_t snapshotBudget() const;
  /// Under view_mutex_: evicts least recently used snapshots from `v` until under budget,
  /// never `keep`.
  void enforceSnapshotBudget(MapView& v, const TileKey* keep) const;
  void flushLocked();
  /// Writes a dirty tree back. `published`: the tree's state is the one the view shows (every
  /// caller but removeRun, which writes rebuilt trees before publishing them).
  void flushTile(Tile& t, bool published = true);
  LeafMask maskOf(ClassId node) const;
  VoxelHit hitOf(const VoxelIndex& index, const ClassBelief& belief, const LeafMask& mask, double distance) const;
  /// Entries of `v` whose bounds come within `box` (by key range when small, else all).
  std::vector<std::pair<TileKey, const TileEntry*>> entriesIn(const MapView& v, const Eigen::AlignedBox3d& box) const;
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
          return std::make_unique<MapStore>(path, can_create ? &create : nullptr, options.sqlite_mmap_bytes);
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
      geo_(std::make_unique<EnuFrame>(options_.origin)),
      grid_(options_.resolution_m, options_.tile_size_m),
      fusion_(options_.fusion) {
  if (num_classes_ < 1 || num_classes_ > kMaxMapClasses)
    throw Error(ErrorKind::kUnsupported, path, "class set has " + std::to_string(num_classes_) + " leaves, a map holds 1.." +
                                                   std::to_string(kMaxMapClasses));
  std::string why;
  if (options.memory_budget_bytes == 0 || options.flush_every_frames == 0)
    throw Error(ErrorKind::kInvalidArgument, "memory_budget_bytes / flush_every_frames", "must be positive");
  auto v = std::make_shared<MapView>();
  {
    std::lock_guard db(reader_db_mutex_);
    v->seq = store_->maxFrameSeq();
    for (const StoredTile& t : store_->allTiles()) {
      const Eigen::AlignedBox3d extent = tileExtent(t.key);
      Eigen::AlignedBox3d bounds = t.bounds_enu;
      if (!bounds.min().allFinite() || !bounds.max().allFinite() || bounds.isEmpty() || !extent.contains(bounds)) {
        warn(path + " tile (" + std::to_string(t.key.tx) + "," + std::to_string(t.key.ty) +
             "): stored bounds lie outside the tile; using the tile's extent");
        bounds = extent;
      }
      v->tiles[t.key] = TileEntry{t.id, bounds, 0, nullptr};
    }
  }
  view_ = std::move(v);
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
  if (options.ray_cast_free_space && !(options.max_range_m > 0 && options.max_range_m <= kMaxRayRangeM))
    throw Error(ErrorKind::kInvalidArgument, "max_range_m",
                "must be in (0, " + std::to_string(static_cast<int>(kMaxRayRangeM)) + "] m when casting rays");
  const Eigen::Isometry3d T_map_lidar = geo_->T_map_lidar(pose);
  if (VoxelIndex g; !grid_.indexOf(T_map_lidar.translation(), &g))
    throw Error(ErrorKind::kInvalidArgument, "pose",
                "the sensor is " + std::to_string(static_cast<long long>(T_map_lidar.translation().head<2>().norm() / 1000)) +
                    " km from the map's origin, beyond what the map can hold (±" +
                    std::to_string(static_cast<long long>(VoxelGrid::kMaxXY * grid_.resolution_m() / 1000)) + " km)");
  const FrameVoxels frame = aggregateScan(scan, T_map_lidar, grid_, num_classes_,
                                          {options.min_range_m, options.max_range_m, options.ray_cast_free_space});
  const std::vector<std::uint64_t> free = freeVoxels(frame, grid_.resolution_m());
  const std::vector<TileTouch> touches = touchedTiles(frame, free, grid_);
  const std::vector<std::uint8_t> blob = encode(frame);
  const std::int64_t before = view()->seq;
  const auto seq = store_->commitFrame(run_id, scan.stamp_ns, scan.frame_id, pose.source,
                                       static_cast<std::int64_t>(frame.points_used), blob, touches);
  if (!seq) return false;

  // Committed. Apply it to the writer's trees (each brought up to the previous frame first),
  // then build the touched tiles' new snapshots, all while queries go on reading the old view.
  std::vector<std::pair<const TileTouch*, std::shared_ptr<Tile>>> targets;
  const std::uint64_t frame_start = tick_.load();
  for (const TileTouch& t : touches) {
    targets.emplace_back(&t, writerTile(t.key, before));
    if (!targets.back().second) throw Error(ErrorKind::kInternal, store_->path(), "tile committed but not found");
  }
  const auto base = view();
  std::vector<std::pair<TileKey, std::shared_ptr<const TileSnapshot>>> fresh;
  std::vector<Tile::Change> changed;
  for (auto& [touch, tile] : targets) {
    changed.clear();
    tile->apply(frame, free, fusion_, num_classes_, *seq, &changed);
    auto it = base->tiles.find(touch->key);
    const TileSnapshot* old = it != base->tiles.end() ? it->second.snapshot.get() : nullptr;
    if (old) {
      std::vector<VoxelChange> changes;
      changes.reserve(changed.size());
      for (const auto& c : changed) changes.push_back(TileSnapshot::changeOf(*tile, c, classes_));
      fresh.emplace_back(touch->key, old->patched(std::move(changes), classes_));
    } else {
      fresh.emplace_back(touch->key, TileSnapshot::fromTile(*tile, classes_));
    }
  }
  // Publish: one pointer swap makes the whole frame visible at once.
  {
    std::lock_guard v(view_mutex_);
    auto next = std::make_shared<MapView>(*view_);
    next->seq = *seq;
    const std::uint64_t now = ++tick_;
    for (std::size_t i = 0; i < fresh.size(); ++i) {
      TileEntry& e = next->tiles[fresh[i].first];
      if (e.snapshot) next->snapshot_bytes -= e.snapshot->memoryBytes();
      e.id = targets[i].second->id();
      e.bounds_enu.extend(targets[i].first->bounds_enu);
      ++e.generation;
      e.snapshot = std::move(fresh[i].second);
      e.snapshot->touch(now);
      next->snapshot_bytes += e.snapshot->memoryBytes();
    }
    enforceSnapshotBudget(*next, nullptr);
    view_ = std::move(next);
  }
  if (++frames_since_flush_ >= options_.flush_every_frames) flushLocked();
  enforceWriterBudget(frame_start);
  return true;
}

void SemanticMapImpl::removeRun(std::int64_t run_id) {
  std::lock_guard w(writer_mutex_);
  const std::vector<TileKey> reset = store_->removeRun(run_id);
  for (const TileKey& k : reset) {
    writer_tiles_.erase(k);
  }
  std::vector<StoredTile> rows;
  std::int64_t seq = 0;
  {
    std::lock_guard db(reader_db_mutex_);
    rows = store_->allTiles();
    seq = store_->maxFrameSeq();
  }
  std::unordered_map<TileKey, const StoredTile*, TileKeyHash> by_key;
  for (const auto& r : rows) by_key[r.key] = &r;
  // Rebuild eagerly from the remaining frames so the store holds materialised tiles again.
  std::vector<std::pair<TileKey, std::shared_ptr<const TileSnapshot>>> fresh;
  for (const TileKey& k : reset) {
    if (!by_key.count(k)) continue;  // no frame touches it any more: deleted
    auto t = writerTile(k, seq);
    if (!t) continue;
    flushTile(*t, /*published=*/false);
    fresh.emplace_back(k, TileSnapshot::fromTile(*t, classes_));
  }
  std::lock_guard v(view_mutex_);
  auto next = std::make_shared<MapView>(*view_);
  next->seq = seq;
  for (const TileKey& k : reset) {
    auto it = next->tiles.find(k);
    if (it == next->tiles.end()) continue;
    if (it->second.snapshot) next->snapshot_bytes -= it->second.snapshot->memoryBytes();
    if (!by_key.count(k)) next->tiles.erase(it);
  }
  for (auto& [k, snap] : fresh) {
    TileEntry& e = next->tiles[k];
    e.id = by_key[k]->id;
    e.bounds_enu = by_key[k]->bounds_enu;
    ++e.generation;
    snap->touch(++tick_);
    next->snapshot_bytes += snap->memoryBytes();
    e.snapshot = std::move(snap);
  }
  enforceSnapshotBudget(*next, nullptr);
  view_ = std::move(next);
  enforceWriterBudget();
}

void SemanticMapImpl::flush() {
  std::lock_guard w(writer_mutex_);
  flushLocked();
}

void SemanticMapImpl::flushLocked() {
  for (auto& [k, wt] : writer_tiles_) flushTile(*wt.tile);
  frames_since_flush_ = 0;
}

void SemanticMapImpl::flushTile(Tile& t, bool published) {
  if (!t.dirty()) return;
  // A published tile's snapshot holds the same voxels as the tree: its counts are the stats.
  std::shared_ptr<const TileSnapshot> snap;
  if (published) {
    const auto v = view();
    auto it = v->tiles.find(t.key());
    if (it != v->tiles.end()) snap = it->second.snapshot;
  }
  const auto stats = snap ? Tile::statsBlob(snap->classCounts()) : t.statsBlob(classes_);
  const auto blob = t.serialise();
  store_->writeTile(t.id(), t.appliedSeq(), blob, stats);
  t.markClean();
}

std::shared_ptr<Tile> SemanticMapImpl::loadTree(const TileKey& key, std::int64_t up_to_seq) const {
  const std::string where = store_->path() + " tile (" + std::to_string(key.tx) + "," + std::to_string(key.ty) + ")";
  for (const bool from_frames : {false, true}) {
    std::vector<StoredFrame> replay;
    std::optional<StoredTile> row;
    {
      std::lock_guard db(reader_db_mutex_);
      row = store_->loadTile(key, up_to_seq, &replay, from_frames);
    }
    if (!row) return nullptr;
    auto t = std::make_shared<Tile>(row->id, key, grid_);
    if (!from_frames && row->tree.empty() && row->applied_seq > 0) {
      // A tree that frames were applied to cannot be empty: the blob was lost.
      warn(where + ": tree missing though frames up to " + std::to_string(row->applied_seq) +
           " were applied to it; rebuilt from its frames");
      continue;
    }
    try {
      t->restore(row->tree, where);
    } catch (const Error& e) {
      // The frames are the source of truth: a damaged or outdated tree is rebuilt from them.
      if (!from_frames) {
        warn(std::string(e.what()) + "; rebuilt from its frames");
        continue;
      }
      throw;
    }
    t->setAppliedSeq(row->applied_seq);
    for (const StoredFrame& f : replay) {
      FrameVoxels frame;
      try {
        frame = decode(f.voxels, where + " frame " + std::to_string(f.seq));
      } catch (const Error& e) {
        // One damaged frame costs its own observations, never the tile's other frames.
        warn(std::string(e.what()) + "; frame left out of the tile");
        continue;
      }
      t->apply(frame, freeVoxels(frame, grid_.resolution_m()), fusion_, num_classes_, f.seq);
    }
    return t;
  }
  return nullptr;
}

std::shared_ptr<Tile> SemanticMapImpl::writerTile(const TileKey& key, std::int64_t up_to_seq) {
  auto it = writer_tiles_.find(key);
  if (it == writer_tiles_.end()) {
    auto t = loadTree(key, up_to_seq);
    if (!t) return nullptr;
    it = writer_tiles_.emplace(key, WriterTile{std::move(t), 0}).first;
  }
  it->second.last_used = ++tick_;
  return it->second.tile;
}

void SemanticMapImpl::enforceWriterBudget(std::uint64_t pinned_after) {
  std::size_t bytes = 0;
  for (const auto& [k, wt] : writer_tiles_) bytes += wt.tile->memoryBytes();
  while (bytes > writerBudget() && writer_tiles_.size() > 1) {
    auto victim = std::min_element(writer_tiles_.begin(), writer_tiles_.end(),
                                   [](const auto& a, const auto& b) { return a.second.last_used < b.second.last_used; });
    // Only the current frame's trees are left: keep them while they fit the whole budget.
    if (victim->second.last_used > pinned_after && bytes <= options_.memory_budget_bytes) break;
    bytes -= victim->second.tile->memoryBytes();
    flushTile(*victim->second.tile);
    writer_tiles_.erase(victim);
  }
  writer_bytes_ = bytes;
}

std::size_t SemanticMapImpl::snapshotBudget() const {
  const std::size_t writer = std::max(writerBudget(), writer_bytes_.load());
  return options_.memory_budget_bytes - std::min(options_.memory_budget_bytes, writer);
}

void SemanticMapImpl::enforceSnapshotBudget(MapView& v, const TileKey* keep) const {
  const std::size_t budget = snapshotBudget();
  while (v.snapshot_bytes > budget) {
    TileEntry* victim = nullptr;
    for (auto& [k, e] : v.tiles)
      if (e.snapshot && !(keep && k == *keep) && (!victim || e.snapshot->lastUsed() < victim->snapshot->lastUsed()))
        victim = &e;
    if (!victim) return;
    v.snapshot_bytes -= victim->snapshot->memoryBytes();
    victim->snapshot.reset();
  }
}

std::shared_ptr<const TileSnapshot> SemanticMapImpl::snapshotOf(const TileKey& key, const TileEntry& e) const {
  if (e.snapshot) {
    e.snapshot->touch(++tick_);
    return e.snapshot;
  }
  std::lock_guard load(load_mutex_);
  {
    const auto now = view();
    auto it = now->tiles.find(key);
    if (it != now->tiles.end() && it->second.generation == e.generation && it->second.snapshot) {
      it->second.snapshot->touch(++tick_);
      return it->second.snapshot;  // another reader loaded it meanwhile
    }
  }
  // The store's tile up to the newest published frame. A frame committed but not yet published
  // is not replayed; the writer publishes a tile it changed with a new generation, so a
  // snapshot of a tile that changed meanwhile serves this query only and is not kept.
  const auto tree = loadTree(key, view()->seq);
  if (!tree) return nullptr;
  auto snap = TileSnapshot::fromTile(*tree, classes_);
  snap->touch(++tick_);
  std::lock_guard v(view_mutex_);
  auto it = view_->tiles.find(key);
  if (it == view_->tiles.end() || it->second.generation != e.generation || it->second.snapshot)
    return snap;
  auto next = std::make_shared<MapView>(*view_);
  TileEntry& entry = next->tiles[key];
  entry.snapshot = snap;
  next->snapshot_bytes += snap->memoryBytes();
  enforceSnapshotBudget(*next, &key);
  view_ = std::move(next);
  return snap;
}

std::vector<std::pair<TileKey, const TileEntry*>> SemanticMapImpl::entriesIn(const MapView& v,
                                                                              const Eigen::AlignedBox3d& box) const {
  std::vector<std::pair<TileKey, const TileEntry*>> out;
  const double s = grid_.tile_size_m();
  const double x0 = std::floor(box.min().x() / s), x1 = std::floor(box.max().x() / s);
  const double y0 = std::floor(box.min().y() / s), y1 = std::floor(box.max().y() / s);
  const double keys = (x1 - x0 + 1) * (y1 - y0 + 1);
  if (std::isfinite(keys) && keys <= double(v.tiles.size())) {
    for (auto tx = static_cast<std::int64_t>(x0); tx <= static_cast<std::int64_t>(x1); ++tx)
      for (auto ty = static_cast<std::int64_t>(y0); ty <= static_cast<std::int64_t>(y1); ++ty) {
        if (tx < INT32_MIN || tx > INT32_MAX || ty < INT32_MIN || ty > INT32_MAX) continue;
        const TileKey k{static_cast<std::int32_t>(tx), static_cast<std::int32_t>(ty)};
        auto it = v.tiles.find(k);
        if (it != v.tiles.end() && it->second.bounds_enu.intersects(box)) out.emplace_back(k, &it->second);
      }
  } else {
    for (const auto& [k, e] : v.tiles)
      if (e.bounds_enu.intersects(box)) out.emplace_back(k, &e);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return out;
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
  if (!(q.min_patch_m2 >= 0 && q.min_patch_m2 <= kMaxMinPatchM2))
    throw Error(ErrorKind::kInvalidArgument, "min_patch_m2", "must be in [0, " + std::to_string(static_cast<int>(kMaxMinPatchM2)) + "]");
  if (q.min_patch_m2 == 0) return nearestVoxels(q);
  // The nearest voxels in growing batches, each kept when its patch is large enough; a batch
  // shorter than asked for means no voxel of the class is left within max_distance_m.
  const LeafMask mask = maskOf(q.cls);
  const auto leaf_bits = static_cast<std::uint16_t>(mask.to_ulong());
  const auto v = view();
  std::unordered_map<std::uint64_t, bool> memo;
  NearestQuery batch = q;
  batch.min_patch_m2 = 0;
  // Most queries: the nearest voxels already lie in a large patch.
  while (true) {
    const std::vector<VoxelHit> hits = nearestVoxels(batch);
    std::vector<VoxelHit> kept;
    for (const VoxelHit& h : hits) {
      VoxelIndex g;
      if (!grid_.indexOf(h.enu, &g)) continue;
      if (patchCovers(*v, g, leaf_bits, q.min_patch_m2, memo)) kept.push_back(h);
      if (kept.size() == static_cast<std::size_t>(q.k)) return kept;
    }
    if (hits.size() < static_cast<std::size_t>(batch.k) || batch.k == 1000) return kept;
    batch.k = std::min(1000, batch.k * 4);
  }
}

bool SemanticMapImpl::patchCovers(const MapView& v, const VoxelIndex& start, std::uint16_t leaf_bits, double need_m2,
                                  std::unordered_map<std::uint64_t, bool>& memo) const {
  if (const auto it = memo.find(VoxelGrid::pack(start)); it != memo.end()) return it->second;
  const double cell_m2 = grid_.resolution_m() * grid_.resolution_m();
  std::unordered_map<TileKey, std::shared_ptr<const TileSnapshot>, TileKeyHash> snapshots;
  const auto member = [&](const VoxelIndex& g) {
    const TileKey key = grid_.tileOf(g);
    auto s = snapshots.find(key);
    if (s == snapshots.end()) {
      const auto e = v.tiles.find(key);
      s = snapshots.emplace(key, e == v.tiles.end() ? nullptr : snapshotOf(key, e->second)).first;
    }
    if (!s->second) return false;
    const SnapshotVoxel* sv = s->second->find(g);
    return sv && (leaf_bits & (1u << sv->best));
  };
  std::vector<VoxelIndex> visited{start};  // breadth first: visited[members] is the next to expand
  std::unordered_set<std::uint64_t> seen{VoxelGrid::pack(start)};
  bool covers = false;
  std::size_t members = 0;
  // Labelled voxels are the surface the lidar saw, one voxel thick: their count × a voxel's face
  // is the patch's surface area (a pavement's horizontal area, a wall's face). Voxels count when
  // found, so a large patch is confirmed after expanding a few of them.
  const auto enough = [&] { return static_cast<double>(visited.size()) * cell_m2 >= need_m2; };
  covers = enough();
  while (members < visited.size() && !covers) {
    const VoxelIndex g = visited[members++];
    for (int dx = -1; dx <= 1 && !covers; ++dx)
      for (int dy = -1; dy <= 1 && !covers; ++dy)
        for (int dz = -1; dz <= 1 && !covers; ++dz) {
          const VoxelIndex n = g + VoxelIndex(dx, dy, dz);
          const std::uint64_t code = VoxelGrid::pack(n);
          if (!seen.insert(code).second) continue;
          if (const auto it = memo.find(code); it != memo.end()) {
            // Part of a patch already searched: it shares that verdict.
            if (it->second) covers = true;
            continue;
          }
          if (!member(n)) continue;
          visited.push_back(n);
          covers = enough();
        }
  }
  // Every visited voxel is connected to the start: a patch that covers the area does so for each
  // of them, and one exhausted below it is the same small patch for each.
  for (const VoxelIndex& g : visited) memo[VoxelGrid::pack(g)] = covers;
  return covers;
}

std::vector<VoxelHit> SemanticMapImpl::nearestVoxels(const NearestQuery& q) const {
  requireFinite(q.at_enu, "at");
  if (q.k < 1 || q.k > 1000) throw Error(ErrorKind::kInvalidArgument, "k", "must be in 1..1000");
  if (!(q.max_distance_m > 0 && q.max_distance_m <= 100000))
    throw Error(ErrorKind::kInvalidArgument, "max_distance_m", "must be in (0, 100000]");
  if (!(q.min_confidence >= 0 && q.min_confidence <= 1))
    throw Error(ErrorKind::kInvalidArgument, "min_confidence", "must be in [0, 1]");
  const LeafMask mask = maskOf(q.cls);
  const auto leaf_bits = static_cast<std::uint16_t>(mask.to_ulong());
  const auto v = view();
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(q.max_distance_m);
  std::vector<std::pair<double, std::pair<TileKey, const TileEntry*>>> tiles;
  for (const auto& e : entriesIn(*v, Eigen::AlignedBox3d(q.at_enu - r, q.at_enu + r)))
    tiles.emplace_back(e.second->bounds_enu.exteriorDistance(q.at_enu), e);
  std::stable_sort(tiles.begin(), tiles.end(), [](const auto& a, const auto& b) { return a.first < b.first; });

  struct Candidate {
    double d;
    VoxelIndex index;
    const SnapshotVoxel* voxel;
  };
  std::vector<Candidate> best;  // sorted, at most k
  const auto k = static_cast<std::size_t>(q.k);
  auto bound = [&] { return best.size() < k ? q.max_distance_m : best.back().d; };
  std::vector<std::shared_ptr<const TileSnapshot>> held;  // keeps candidates' records alive
  std::vector<std::pair<double, const SnapshotBlock*>> blocks;
  for (const auto& [tile_distance, entry] : tiles) {
    if (tile_distance > bound()) break;
    auto snap = snapshotOf(entry.first, *entry.second);
    if (!snap) continue;
    // Blocks holding the class, by distance (float, tile-local: only a filter and an order;
    // the hits' distances below are exact).
    blocks.clear();
    const Eigen::Vector3f local = (q.at_enu - snap->origin()).cast<float>();
    const auto side = static_cast<float>(snap->blockSide_m());
    const auto& refs = snap->blockRefs();
    const float slack = 1e-3f + 1e-6f * local.norm();  // float rounding of far query points
    const float block_limit = static_cast<float>(bound()) + slack;
    for (std::size_t i = 0; i < refs.size(); ++i) {
      if (!(refs[i].leaf_mask & leaf_bits)) continue;
      float d2 = 0;
      for (int a = 0; a < 3; ++a) {
        const float lo = refs[i].min_local_m[a], v = local[a];
        const float e = v < lo ? lo - v : (v > lo + side ? v - lo - side : 0.0f);
        d2 += e * e;
      }
      if (d2 <= block_limit * block_limit) blocks.emplace_back(double(std::sqrt(d2) - slack), snap->blocks()[i].get());
    }
    // Nearest blocks first, popped from a heap: most queries end after a block or two.
    const auto farther = [](const auto& a, const auto& b) { return a.first > b.first; };
    std::make_heap(blocks.begin(), blocks.end(), farther);
    // Voxel centres in tile-local float metres: a cheap squared-distance filter (with the same
    // slack) so that only voxels that may enter the k best pay for the exact distance.
    const auto res = static_cast<float>(grid_.resolution_m());
    // Tile-local x index whose voxel centre is the query's x (clamped: far queries stay finite).
    const int x_query = static_cast<int>(std::clamp(std::ceil(local.x() / res - 0.5f), -1e6f, 1e6f));
    float limit = static_cast<float>(bound()) + slack, limit2 = limit * limit;
    const auto consider = [&](const SnapshotVoxel& sv, float dx) {
      if (!(leaf_bits & (1u << sv.best))) return;
      const float dy = (static_cast<float>(sv.y) + 0.5f) * res - local.y();
      const float dz = (static_cast<float>(sv.z) + 0.5f) * res - local.z();
      if (dx * dx + dy * dy + dz * dz > limit2) return;
      const VoxelIndex g = snap->globalIndex(sv);
      const double d = (grid_.centre(g) - q.at_enu).norm();
      if (d > bound()) return;
      if (q.min_confidence > 0 && confidenceOf(sv.belief, mask, num_classes_) < q.min_confidence) return;
      const Candidate c{d, g, &sv};
      auto at = std::upper_bound(best.begin(), best.end(), c, [](const Candidate& a, const Candidate& b) {
        return a.d < b.d || (a.d == b.d && VoxelGrid::pack(a.index) < VoxelGrid::pack(b.index));
      });
      best.insert(at, c);
      if (best.size() > k) best.pop_back();
      limit = static_cast<float>(bound()) + slack;
      limit2 = limit * limit;
    };
    for (auto end = blocks.end(); end != blocks.begin(); --end) {
      std::pop_heap(blocks.begin(), end, farther);
      if ((end - 1)->first > bound()) break;
      // A block's voxels are sorted by x first: sweep outwards from the query's x, each side
      // ending where the x gap alone exceeds the bound.
      const SnapshotBlock& block = *(end - 1)->second;
      const std::vector<SnapshotVoxel>& vs = block.voxels;
      const int block_x0 = vs.front().x & ~(kBlockVoxels - 1);
      const int x_split = std::clamp(x_query - block_x0, 0, kBlockVoxels);
      const auto split = vs.begin() + block.x_begin[static_cast<std::size_t>(x_split)];
      for (auto it = split; it != vs.end(); ++it) {
        const float dx = (static_cast<float>(it->x) + 0.5f) * res - local.x();
        if (dx > limit) break;
        consider(*it, dx);
      }
      for (auto it = split; it != vs.begin();) {
        --it;
        const float dx = (static_cast<float>(it->x) + 0.5f) * res - local.x();
        if (-dx > limit) break;
        consider(*it, dx);
      }
    }
    held.push_back(std::move(snap));
  }
  std::vector<VoxelHit> hits;
  hits.reserve(best.size());
  for (const auto& c : best) hits.push_back(hitOf(c.index, c.voxel->belief, mask, c.d));
  return hits;
}

void SemanticMapImpl::forEachVoxel(const Eigen::AlignedBox3d& box_enu,
                                   const std::function<void(const MapVoxel&)>& visit) const {
  const Eigen::AlignedBox3d box = box_enu.isEmpty() ? everywhere() : box_enu;
  const auto v = view();
  for (const auto& [key, entry] : entriesIn(*v, box)) {
    const auto snap = snapshotOf(key, *entry);
    if (!snap) continue;
    for (const auto& b : snap->blocks()) {
      if (!snap->blockBox(*b).intersects(box)) continue;
      for (const SnapshotVoxel& sv : b->voxels) {
        const VoxelIndex g = snap->globalIndex(sv);
        const Eigen::Vector3d c = grid_.centre(g);
        if (box.contains(c)) visit(MapVoxel{g, c, sv.belief, sv.occupancy()});
      }
    }
  }
}

std::vector<VoxelHit> SemanticMapImpl::box(const BoxQuery& q) const {
  Eigen::AlignedBox3d box = q.box_enu;
  if (q.radius_m) {
    requireFinite(q.centre_enu, "centre");
    if (!(*q.radius_m > 0 && *q.radius_m <= 1000)) throw Error(ErrorKind::kInvalidArgument, "radius_m", "must be in (0, 1000]");
    const Eigen::AlignedBox3d sphere(q.centre_enu - Eigen::Vector3d::Constant(*q.radius_m),
                                     q.centre_enu + Eigen::Vector3d::Constant(*q.radius_m));
    box = box.isEmpty() ? sphere : box.intersection(sphere);
    if (box.isEmpty()) return {};
  }
  if (box.isEmpty() || !box.min().allFinite() || !box.max().allFinite())
    throw Error(ErrorKind::kInvalidArgument, "box", "must be a finite, non-empty box");
  if (q.limit == 0 || q.limit > 1000000) throw Error(ErrorKind::kInvalidArgument, "limit", "must be in 1..1000000");
  std::optional<LeafMask> mask;
  if (q.cls) mask = maskOf(*q.cls);
  std::vector<std::pair<std::uint64_t, MapVoxel>> found;
  const double r2 = q.radius_m ? *q.radius_m * *q.radius_m : 0.0;
  forEachVoxel(box, [&](const MapVoxel& v) {
    if (q.radius_m && (v.enu - q.centre_enu).squaredNorm() > r2) return;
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
    hits.push_back(hitOf(v.index, v.belief, own, q.radius_m ? (v.enu - q.centre_enu).norm() : 0.0));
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
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_m);
  const Eigen::AlignedBox3d box(at - r, at + r);
  const double r2 = radius_m * radius_m;
  const auto v = view();
  for (const auto& [key, entry] : entriesIn(*v, box)) {
    const auto snap = snapshotOf(key, *entry);
    if (!snap) continue;
    for (const auto& b : snap->blocks()) {
      if (snap->blockBox(*b).exteriorDistance(at) > radius_m) continue;
      for (const SnapshotVoxel& sv : b->voxels)
        if ((snap->centre(sv) - at).squaredNorm() <= r2 && sv.specific < counts.size()) ++counts[sv.specific];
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
  const auto v = view();
  const TileKey key = grid_.tileOf(g);
  auto it = v->tiles.find(key);
  if (it == v->tiles.end()) return std::nullopt;
  const auto snap = snapshotOf(key, it->second);
  if (!snap) return std::nullopt;
  const SnapshotVoxel* sv = snap->find(g);
  if (!sv) return std::nullopt;
  const LeafMask own = maskOf(ClassId(sv->specific));
  return hitOf(g, sv->belief, own, (grid_.centre(g) - enu).norm());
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

std::vector<Eigen::AlignedBox3d> SemanticMapImpl::tileBounds() const {
  const auto v = view();
  std::vector<Eigen::AlignedBox3d> out;
  out.reserve(v->tiles.size());
  for (const auto& [key, entry] : v->tiles) out.push_back(entry.bounds_enu);
  return out;
}

MapInfo SemanticMapImpl::info() const {
  MapInfo mi;
  mi.origin = options_.origin;
  mi.resolution_m = options_.resolution_m;
  mi.tile_size_m = options_.tile_size_m;
  mi.model_id = options_.model_id;
  mi.schema_version = store_->meta().schema_version;
  {
    std::lock_guard lock(warnings_mutex_);
    mi.warnings.assign(warnings_.begin(), warnings_.end());
  }
  std::vector<std::int64_t> counts(classes_.size(), 0);
  const auto v = view();
  std::vector<StoredTile> rows;
  {
    std::lock_guard db(reader_db_mutex_);
    mi.frames = store_->frameCount();
    for (const auto& r : store_->runs()) mi.runs.push_back({r.id, r.source, r.model, r.started_utc, r.frames});
    rows = store_->allTiles();
  }
  for (const auto& row : rows) {
    auto it = v->tiles.find(row.key);
    if (it == v->tiles.end()) continue;  // committed after this view
    ++mi.tiles;
    mi.bounds_enu.extend(it->second.bounds_enu);
    std::vector<std::int64_t> c;
    if (it->second.snapshot) {
      c = it->second.snapshot->classCounts();
    } else if (row.applied_seq >= row.last_frame_seq && !row.stats.empty()) {
      c = Tile::parseStats(row.stats);
    } else if (auto snap = snapshotOf(row.key, it->second)) {
      c = snap->classCounts();
    }
    for (std::size_t i = 0; i < std::min(c.size(), counts.size()); ++i) counts[i] += c[i];
  }
  for (const auto& [k, e] : v->tiles) mi.loaded_tiles += e.snapshot ? 1 : 0;
  mi.writer_bytes = static_cast<std::int64_t>(writer_bytes_.load());
  mi.loaded_bytes = static_cast<std::int64_t>(v->snapshot_bytes) + mi.writer_bytes;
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

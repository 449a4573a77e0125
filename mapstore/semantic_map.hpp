#pragma once
// The persistent semantic map: labelled scans fused into georeferenced SemanticOcTree tiles,
// stored in one SQLite file, queried by planners and people.
//
// Thread model: one writer thread (beginRun / integrate / removeRun / flush) and any number of
// concurrent reader threads (queries, info, export). Readers always see committed state: a
// frame becomes visible to queries only after its transaction committed, and each query sees
// either all or none of a frame. docs/map.md describes the design (tiles, LRU, store, locks).
//
// Processes: a map file may be read by other processes while one process writes; a map opened
// in a process sees the frames committed before it was opened (and its own).
//
// This is the public surface the CLI and the HTTP API use. Internals (tiles, LRU, store) live
// in their own headers/files under mapstore/.
#include <functional>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mapstore/fusion.hpp"
#include "mapstore/voxel_grid.hpp"
#include "pipeline/class_set.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"
#include "pipeline/labelled_scan.hpp"

namespace semmap {

struct MapOptions {
  GeoPoint origin;               // geodetic origin of the ENU world frame (fixed at creation)
  double resolution_m = 0.1;     // voxel edge length
  double tile_size_m = 64.0;     // square tiles in x/y
  std::size_t memory_budget_bytes = 512u << 20;  // LRU budget for loaded tiles
  std::string model_id;          // which model labels go in (provenance)
  /// How class observations are fused (fixed at creation; docs/map.md has the comparison).
  FusionParams fusion;
  /// Materialised tiles are written back every this many frames (and on flush / close);
  /// frames are always committed one by one, so this only trades replay time against I/O.
  std::size_t flush_every_frames = 50;
  /// When false, open() never creates a map (a missing or empty file is an Error): readers
  /// such as `semmap query` set it so that a typo does not create a map at the origin.
  bool create_if_missing = true;
  /// > 0: the map writer reads the SQLite file through a memory map of up to this many bytes.
  /// Fusing a frame then costs ~6 ms less CPU on a busy 1 km street (36 → 30.5 ms in
  /// BM_WriterFrameOnKilometre: SQLite re-reads each touched tile's stored tree), but the mapped
  /// pages — the kernel's page cache of the map file, clean and reclaimable — count in the
  /// process's RSS: +107 MB on the 1 km map (heap and anonymous memory unchanged). 0 (default):
  /// plain reads.
  std::size_t sqlite_mmap_bytes = 0;
  /// Told of damage the map found and repaired as it went (a tile tree rebuilt from its frames,
  /// a damaged frame left out, impossible tile bounds reset): one sentence each, from whichever
  /// thread found it. The latest are also in MapInfo::warnings.
  std::function<void(const std::string&)> on_warning;

  /// Names the offending field in *why when invalid.
  bool isValid(std::string* why = nullptr) const;
};

struct IntegrateOptions {
  bool ray_cast_free_space = false;  // clear voxels along each ray (slower; lets movers fade)
  double max_range_m = 60.0;         // ignore returns further than this (≤ kMaxRayRangeM with ray casting)
  double min_range_m = 0.5;          // ignore returns closer than this (the vehicle itself)
};

struct RunInfo {
  std::int64_t id = 0;
  std::string source;
  std::string model;
  std::string started_utc;
  std::int64_t frames = 0;
};

struct MapInfo {
  GeoPoint origin;
  double resolution_m = 0;
  double tile_size_m = 0;
  Eigen::AlignedBox3d bounds_enu;  // empty when the map is empty
  /// Labelled voxels per class node (leaves and inner nodes, by specificClass()), every node listed.
  std::vector<std::pair<std::string, std::int64_t>> class_voxel_counts;
  std::int64_t voxels = 0;
  std::int64_t tiles = 0;
  std::int64_t frames = 0;
  std::vector<RunInfo> runs;
  std::string model_id;
  int schema_version = 0;
  /// Tiles whose query snapshot is in memory, and the estimated size of everything the map
  /// holds in memory (snapshots + the writer's trees) [bytes].
  std::int64_t loaded_tiles = 0;
  std::int64_t loaded_bytes = 0;
  /// Of loaded_bytes: the trees the writer keeps for the tiles it fused into last [bytes].
  std::int64_t writer_bytes = 0;
  /// The latest damage found and repaired since the map was opened (MapOptions::on_warning).
  std::vector<std::string> warnings;
};

struct VoxelHit {
  Eigen::Vector3d enu;   // voxel centre [m]
  GeoPoint wgs84;
  ClassId cls;           // the most specific class the fused belief supports (specificClass)
  float confidence = 0;  // fused posterior of the queried class (nearest with an inner node:
                         // summed over its leaves), else of cls, in [0,1]
  std::uint32_t observations = 0;
  double distance_m = 0;  // from the query point (0 for box queries without a radius)
};

/// The minimum patch that `semmap query nearest`, `GET /v1/nearest` and `semmap eval-map` ask for
/// unless told otherwise [m²]: any voxel. A planner that wants a place to go to asks for 1 m²
/// (far more answers right, docs/map.md "Answers a planner can use"); it is not the default
/// because the patch search costs ~34× a plain query, which on 2 cores starves live mapping.
inline constexpr double kDefaultMinPatchM2 = 0.0;
/// The largest minimum patch a query may ask for [m²] (bounds the search's work).
inline constexpr double kMaxMinPatchM2 = 100.0;

struct NearestQuery {
  Eigen::Vector3d at_enu = Eigen::Vector3d::Zero();
  ClassId cls;   // a leaf or an inner node (wall = any wall leaf)
  int k = 1;     // 1..1000
  double max_distance_m = 50.0;
  double min_confidence = 0.0;
  /// A place to go to, not a stray voxel: only voxels whose patch — the 26-connected voxels of
  /// the class around it — covers at least this surface area [m²] (its voxels × resolution²:
  /// labelled voxels are the one-voxel-thick surface the lidar saw). 0 = any voxel. In
  /// [0, kMaxMinPatchM2].
  double min_patch_m2 = 0.0;
};

struct BoxQuery {
  Eigen::AlignedBox3d box_enu;
  std::optional<ClassId> cls;
  double min_confidence = 0.0;
  std::size_t limit = 10000;  // paging: at most this many hits
  std::size_t offset = 0;
  /// Radius query: when set, only voxels whose centre lies within radius_m (3-D) of centre_enu,
  /// with distance_m filled in; box_enu may be left empty (the sphere's bounding box is used).
  std::optional<double> radius_m;
  Eigen::Vector3d centre_enu = Eigen::Vector3d::Zero();
};

struct DescribeOptions {
  double min_fraction = 0.1;  // a class is named when at least this fraction of the voxels has it
  std::size_t max_classes = 4;  // at most this many classes in the text
};

struct PlaceDescription {
  std::string text;  // "Pavement and Brick wall and Vehicle"
  std::vector<std::pair<ClassId, double>> fractions;  // by descending fraction
  std::int64_t voxels = 0;
};

struct CostmapRequest {
  Eigen::AlignedBox2d box_enu;  // x/y extent
  double resolution_m = 0.5;
  std::vector<std::pair<ClassId, std::uint8_t>> class_costs;  // 0 free .. 254 lethal
  std::uint8_t unknown_cost = 255;  // ROS "unknown"
  /// Cost of labelled voxels whose class no entry of class_costs covers (an observed thing of
  /// no stated cost is treated as an obstacle).
  std::uint8_t unlisted_cost = 254;
  /// Only voxels with centre z in [first, second] (ENU metres) count; all heights when empty.
  std::optional<std::pair<double, double>> z_range_m;
};

struct Costmap {
  int width = 0, height = 0;          // cells; row 0 is the *south* edge (ROS convention)
  double resolution_m = 0;
  Eigen::Vector2d origin_enu;         // south-west corner
  std::vector<std::uint8_t> cells;    // width*height
};

/// One labelled, occupied voxel with its full fused belief (export, read-back).
struct MapVoxel {
  VoxelIndex index = VoxelIndex::Zero();     // global voxel index (VoxelGrid)
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();  // centre [m]
  ClassBelief belief;
  float occupancy = 0;  // probability
};

class SemanticMap {
 public:
  /// Opens or creates the map file. Creating needs options.origin; opening an existing map
  /// ignores origin/resolution in `options` (they are stored). Throws Error.
  static std::unique_ptr<SemanticMap> open(const std::string& path, const MapOptions& options,
                                           const ClassSet& classes = ClassSet::defaultSet());
  virtual ~SemanticMap() = default;

  // ---- writing (single writer) ----
  /// The run for this source and model: an existing one (so an interrupted ingest resumes
  /// into it) or a new one. Returns its id. `source` names the sensor (drivers'
  /// sourceIdentity): frames are identified by it and their stamp.
  virtual std::int64_t beginRun(const std::string& source, const std::string& model) = 0;
  /// Fuses one labelled scan; commits it in one transaction before returning. Returns false
  /// (and does nothing) when the map already holds the frame (see hasFrame): a resumed,
  /// repeated or re-labelled ingest of the same frames never fuses them twice.
  virtual bool integrate(std::int64_t run_id, const LabelledScan& scan, const Pose& pose,
                         const IntegrateOptions& options = {}) = 0;
  /// Deletes the run's frames and rebuilds every tile they touched from the other runs'
  /// stored frames. Throws Error(kNotFound) for an unknown run.
  virtual void removeRun(std::int64_t run_id) = 0;
  /// Writes every changed tile back to the store (also done every flush_every_frames frames
  /// and on destruction). Frames are durable without it.
  virtual void flush() = 0;

  // ---- reading (any thread) ----
  virtual MapInfo info() const = 0;
  /// The bounds of every tile the map holds (ENU), cheap: where the map has anything.
  virtual std::vector<Eigen::AlignedBox3d> tileBounds() const = 0;
  /// True when the map already holds this frame: a frame with this stamp from the run's source,
  /// under any model (the frame integrate() would refuse as a duplicate). Cheap: a resumed
  /// ingest asks before it loads or labels a frame.
  virtual bool hasFrame(std::int64_t run_id, std::int64_t stamp_ns) const = 0;
  /// SQLite's PRAGMA integrity_check report ("ok" when sound).
  virtual std::string integrityCheck() const = 0;
  virtual const ClassSet& classes() const = 0;
  virtual std::vector<VoxelHit> nearest(const NearestQuery& q) const = 0;
  virtual std::vector<VoxelHit> box(const BoxQuery& q) const = 0;
  /// Classes of the labelled voxels within radius_m (3-D) of at_enu, in the paper's style.
  virtual PlaceDescription describe(const Eigen::Vector3d& at_enu, double radius_m) const = 0;
  virtual PlaceDescription describe(const Eigen::Vector3d& at_enu, double radius_m,
                                    const DescribeOptions& options) const = 0;
  /// The labelled occupied voxel containing `enu`, if any (confidence of its arg-max class).
  virtual std::optional<VoxelHit> voxelAt(const Eigen::Vector3d& enu) const = 0;
  /// Streams every labelled occupied voxel whose centre lies in box_enu (all when empty),
  /// tile by tile. Holds the read lock throughout: keep `visit` cheap and non-reentrant.
  virtual void forEachVoxel(const Eigen::AlignedBox3d& box_enu, const std::function<void(const MapVoxel&)>& visit) const = 0;
  virtual Costmap costmap(const CostmapRequest& request) const = 0;

  // ---- georeferencing ----
  virtual Eigen::Vector3d toEnu(const GeoPoint& p) const = 0;
  virtual GeoPoint toWgs84(const Eigen::Vector3d& enu) const = 0;

  // ---- export: mapstore/export.hpp (free functions over forEachVoxel) ----
};

}  // namespace semmap

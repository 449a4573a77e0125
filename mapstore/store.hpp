#pragma once
// The SQLite file behind a SemanticMap: schema, migrations and every SQL statement.
//
// Schema (version 2; version 1 differs only in the tile tree blob format, so migrating 1 → 2
// empties every tile's tree and the tiles rebuild from their frames on first load):
//   meta(key, value)                 magic, origin, resolution, tile size, class set, model,
//                                    fusion rule, creation time (schema version = user_version)
//   runs(id, source, model, started_utc)               provenance of each ingest; UNIQUE(source, model)
//   frames(seq AUTOINCREMENT, run_id, stamp_ns, frame_id, pose_source, points, voxels BLOB)
//                                    one row per integrated frame; `voxels` is the FrameVoxels
//                                    record (frame_voxels.hpp) the map can be rebuilt from
//   tiles(id, tx, ty, applied_seq, last_frame_seq, version, bounds, stats BLOB, tree BLOB)
//                                    materialised tiles: `tree` holds every frame with
//                                    seq <= applied_seq; later frames are replayed on load
//   frame_tiles(tile_id, frame_seq, bounds)            which frames change which tile
//   tile_rtree  R*Tree over tile bounds (ENU metres)
//
// Durability: WAL, synchronous=NORMAL (a commit that returned survives a process crash; a
// power cut may lose the last commits but never corrupts), one write transaction per frame.
// Two connections: the writer's and a reader's; readers see committed snapshots only.
// Each method documents which connection it uses; callers serialise use of each connection.
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "mapstore/fusion.hpp"
#include "mapstore/frame_voxels.hpp"
#include "mapstore/sqlite.hpp"
#include "mapstore/voxel_grid.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

struct StoredMeta {
  GeoPoint origin;
  double resolution_m = 0.1;
  double tile_size_m = 64.0;
  std::string class_set_text;  // ClassSet::write() form
  std::string model_id;
  FusionParams fusion;
  std::string created_utc;
  int schema_version = 0;
};

struct StoredRun {
  std::int64_t id = 0;
  std::string source, model, started_utc;
  std::int64_t frames = 0;
};

struct StoredTile {
  std::int64_t id = 0;
  TileKey key;
  std::int64_t applied_seq = 0;     // frames up to here are inside `tree`
  std::int64_t last_frame_seq = 0;  // newest frame touching the tile
  std::int64_t version = 0;         // bumped on every write of `tree`
  Eigen::AlignedBox3d bounds_enu;
  std::vector<std::uint8_t> stats;  // per-class voxel counts (tile.hpp), empty when unwritten
  std::vector<std::uint8_t> tree;   // SemanticOcTree stream, empty when never materialised
};

struct StoredFrame {
  std::int64_t seq = 0;
  std::vector<std::uint8_t> voxels;
};

class MapStore {
 public:
  static constexpr int kSchemaVersion = 2;

  /// Opens `path`; creates and initialises it from `create_meta` when the file is missing or
  /// an empty database (create_meta == nullptr then throws kNotFound / kInvalidArgument).
  /// An existing file is checked before anything is written to it: not SQLite or failing
  /// PRAGMA quick_check → kCorrupt; SQLite but not a semmap map → kUnsupported; a newer
  /// schema → kUnsupported; an older one is migrated in one transaction.
  /// `mmap_bytes` > 0: the writer's connection reads the file through a memory map of up to that
  /// size (PRAGMA mmap_size; see MapOptions::sqlite_mmap_bytes).
  MapStore(const std::string& path, const StoredMeta* create_meta, std::size_t mmap_bytes = 0);
  ~MapStore();

  const StoredMeta& meta() const { return meta_; }
  const std::string& path() const { return path_; }
  /// The file is on read-only storage: opened immutable, every write throws kUnsupported.
  bool readOnly() const { return read_only_; }

  // ---- writer connection ----
  /// The run with this source and model (resume), or a new one.
  std::int64_t findOrCreateRun(const std::string& source, const std::string& model, const std::string& started_utc);
  /// In one transaction: the frame row, its tile rows (created or bounds extended), R*Tree and
  /// frame_tiles. Returns the frame's seq, or nullopt when the map already holds the frame: a
  /// frame with this stamp in any run of the same source (whatever its model).
  std::optional<std::int64_t> commitFrame(std::int64_t run_id, std::int64_t stamp_ns, const std::string& frame_id,
                                          const std::string& pose_source, std::int64_t points,
                                          std::span<const std::uint8_t> voxels, std::span<const TileTouch> touches);
  /// Writes a materialised tile (tree + stats) valid up to applied_seq.
  void writeTile(std::int64_t tile_id, std::int64_t applied_seq, std::span<const std::uint8_t> tree,
                 std::span<const std::uint8_t> stats);
  /// Deletes the run and its frames; resets every tile they touched to "rebuild from frames"
  /// (tree emptied, applied_seq 0, bounds recomputed from the remaining frames; tiles no
  /// frame touches any more are deleted). Returns the keys of the reset tiles.
  /// Throws kNotFound for an unknown run.
  std::vector<TileKey> removeRun(std::int64_t run_id);
  /// Writer-side run check (same connection as commitFrame).
  bool runExists(std::int64_t run_id);

  // ---- reader connection (callers hold the reader lock) ----
  /// Whether a run of `run_id`'s source holds a frame with this stamp (as commitFrame checks).
  bool hasFrame(std::int64_t run_id, std::int64_t stamp_ns);
  std::int64_t maxFrameSeq();
  std::vector<StoredRun> runs();
  std::int64_t frameCount();
  /// Tiles whose bounds intersect `box` (R*Tree), without blobs.
  std::vector<StoredTile> tilesIn(const Eigen::AlignedBox3d& box);
  /// All tiles, without blobs.
  std::vector<StoredTile> allTiles();
  /// In one read snapshot: the tile row with blobs (nullopt if unknown) and the frames with
  /// seq in (tile.applied_seq, up_to_seq] touching it, in seq order. `from_frames`: ignore
  /// the stored tree (returned empty, applied_seq 0) and return every frame up to up_to_seq,
  /// to rebuild a tile whose tree is damaged.
  std::optional<StoredTile> loadTile(const TileKey& key, std::int64_t up_to_seq, std::vector<StoredFrame>* replay,
                                     bool from_frames = false);
  /// PRAGMA integrity_check == "ok" (on the reader connection).
  bool integrityOk(std::string* report = nullptr);

 private:
  void requireWritable() const;

  std::string path_;
  bool read_only_ = false;
  StoredMeta meta_;
  std::unique_ptr<sql::Database> writer_;
  std::unique_ptr<sql::Database> reader_;
  void checkExisting(sql::Database& db);
  void initialise(sql::Database& db, const StoredMeta& meta);
  void migrate(sql::Database& db, int from_version);
  void readMeta(sql::Database& db);
};

}  // namespace semmap

#include "mapstore/store.hpp"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr const char* kMagic = "semmap-map";

/// Schema version 1. Later versions append a migration; never edit a released one.
const char* const kSchemaV1 = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;
CREATE TABLE runs(
  id INTEGER PRIMARY KEY,
  source TEXT NOT NULL,
  model TEXT NOT NULL,
  started_utc TEXT NOT NULL,
  UNIQUE(source, model));
CREATE TABLE frames(
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  stamp_ns INTEGER NOT NULL,
  frame_id TEXT NOT NULL,
  pose_source TEXT NOT NULL,
  points INTEGER NOT NULL,
  voxels BLOB NOT NULL,
  UNIQUE(run_id, stamp_ns));
CREATE TABLE tiles(
  id INTEGER PRIMARY KEY,
  tx INTEGER NOT NULL,
  ty INTEGER NOT NULL,
  applied_seq INTEGER NOT NULL DEFAULT 0,
  last_frame_seq INTEGER NOT NULL DEFAULT 0,
  version INTEGER NOT NULL DEFAULT 0,
  min_x REAL NOT NULL, min_y REAL NOT NULL, min_z REAL NOT NULL,
  max_x REAL NOT NULL, max_y REAL NOT NULL, max_z REAL NOT NULL,
  stats BLOB,
  tree BLOB,
  UNIQUE(tx, ty));
CREATE TABLE frame_tiles(
  tile_id INTEGER NOT NULL REFERENCES tiles(id),
  frame_seq INTEGER NOT NULL REFERENCES frames(seq),
  min_x REAL NOT NULL, min_y REAL NOT NULL, min_z REAL NOT NULL,
  max_x REAL NOT NULL, max_y REAL NOT NULL, max_z REAL NOT NULL,
  PRIMARY KEY(tile_id, frame_seq)) WITHOUT ROWID;
CREATE INDEX frame_tiles_by_frame ON frame_tiles(frame_seq);
CREATE VIRTUAL TABLE tile_rtree USING rtree(id, min_x, max_x, min_y, max_y, min_z, max_z);
)sql";

/// A frame is its sensor (the run's source) and its stamp, whatever model labelled it: the
/// same frames fused by another run of the same source are already in the map.
constexpr const char* kFrameOfSameSource =
    "SELECT 1 FROM frames WHERE stamp_ns=?2 AND run_id IN "
    "(SELECT id FROM runs WHERE source=(SELECT source FROM runs WHERE id=?1)) LIMIT 1";

using Migration = std::function<void(sql::Database&)>;
/// migrations()[v] takes a database from schema version v to v + 1.
const std::vector<Migration>& migrations() {
  static const std::vector<Migration> m = {
      [](sql::Database& db) { db.exec(kSchemaV1); },
      // 1 → 2: tile trees are stored as OctoMap node data only (tile.cpp, tree version 2).
      // Frames are the source of truth: drop the old trees, tiles rebuild from frames.
      [](sql::Database& db) { db.exec("UPDATE tiles SET tree=NULL, stats=NULL, applied_seq=0"); },
  };
  return m;
}

std::string formatDouble(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

double parseDouble(const std::map<std::string, std::string>& kv, const std::string& key, const std::string& where) {
  auto it = kv.find(key);
  if (it == kv.end()) throw Error(ErrorKind::kCorrupt, where, "meta key '" + key + "' missing");
  try {
    std::size_t used = 0;
    const double v = std::stod(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument(key);
    return v;
  } catch (const std::exception&) {
    throw Error(ErrorKind::kCorrupt, where, "meta key '" + key + "' is not a number: '" + it->second + "'");
  }
}

Eigen::AlignedBox3d boxFrom(const sql::Query& q, int first_col) {
  Eigen::AlignedBox3d b;
  b.min() << q.getDouble(first_col), q.getDouble(first_col + 1), q.getDouble(first_col + 2);
  b.max() << q.getDouble(first_col + 3), q.getDouble(first_col + 4), q.getDouble(first_col + 5);
  return b;
}

void bindBox(sql::Query& q, int first, const Eigen::AlignedBox3d& b) {
  for (int a = 0; a < 3; ++a) q.bind(first + a, b.min()[a]);
  for (int a = 0; a < 3; ++a) q.bind(first + 3 + a, b.max()[a]);
}

void upsertRtree(sql::Database& db, std::int64_t id, const Eigen::AlignedBox3d& b) {
  sql::Query q(db, "INSERT OR REPLACE INTO tile_rtree(id,min_x,max_x,min_y,max_y,min_z,max_z) VALUES(?,?,?,?,?,?,?)");
  q.bind(1, id).bind(2, b.min().x()).bind(3, b.max().x()).bind(4, b.min().y()).bind(5, b.max().y());
  q.bind(6, b.min().z()).bind(7, b.max().z()).run();
}

constexpr const char* kTileColumns = "id,tx,ty,applied_seq,last_frame_seq,version,min_x,min_y,min_z,max_x,max_y,max_z";

StoredTile tileFrom(const sql::Query& q) {
  StoredTile t;
  t.id = q.getInt(0);
  t.key = {static_cast<std::int32_t>(q.getInt(1)), static_cast<std::int32_t>(q.getInt(2))};
  t.applied_seq = q.getInt(3);
  t.last_frame_seq = q.getInt(4);
  t.version = q.getInt(5);
  t.bounds_enu = boxFrom(q, 6);
  return t;
}

}  // namespace

namespace {

/// A map file SQLite cannot write: the file, or its folder (where the -wal and -shm files live),
/// is not writable — read-only media, a read-only mount or permissions.
bool onReadOnlyStorage(const std::string& path) {
  const std::filesystem::path folder = std::filesystem::absolute(path).parent_path();
  return ::access(path.c_str(), W_OK) != 0 || ::access(folder.c_str(), W_OK) != 0;
}

}  // namespace

MapStore::MapStore(const std::string& path, const StoredMeta* create_meta, std::size_t mmap_bytes) : path_(path) {
  const bool exists = std::filesystem::exists(path);
  if (!exists && !create_meta) throw Error(ErrorKind::kNotFound, path, "no such map file");
  // A map on read-only storage opens for reading (immutable: no locks, no -wal / -shm files);
  // every write is then refused with a clear error.
  read_only_ = exists && onReadOnlyStorage(path);
  writer_ = std::make_unique<sql::Database>(path, read_only_ ? sql::Database::Mode::kImmutable
                                                  : exists   ? sql::Database::Mode::kReadWrite
                                                             : sql::Database::Mode::kCreate);
  sql::Database& db = *writer_;
  const bool empty = exists ? (checkExisting(db), db.scalarInt("SELECT count(*) FROM sqlite_master") == 0) : true;
  if (empty) {
    if (!create_meta)
      throw Error(ErrorKind::kInvalidArgument, path, "empty database: creating a map needs an origin");
    requireWritable();
    db.exec("PRAGMA journal_mode=WAL");
    initialise(db, *create_meta);
  } else {
    const int version = static_cast<int>(db.scalarInt("PRAGMA user_version"));
    if (version > kSchemaVersion)
      throw Error(ErrorKind::kUnsupported, path,
                  "map schema version " + std::to_string(version) + " is newer than this semmap's (" +
                      std::to_string(kSchemaVersion) + ")");
    if (read_only_ && version < kSchemaVersion)
      throw Error(ErrorKind::kUnsupported, path,
                  "map schema version " + std::to_string(version) +
                      " needs migrating, which read-only storage does not allow: copy the map to writable storage");
    if (!read_only_ && db.scalarText("PRAGMA journal_mode") != "wal") db.exec("PRAGMA journal_mode=WAL");
    if (version < kSchemaVersion) migrate(db, version);
  }
  db.exec("PRAGMA synchronous=NORMAL");
  db.exec("PRAGMA journal_size_limit=67108864");  // the WAL shrinks back to 64 MB after checkpoints
  db.exec("PRAGMA foreign_keys=ON");
  // The writer's page cache: each frame inserts ~0.3 MB of records into B-trees whose inner
  // pages it keeps re-reading; 16 MB (instead of SQLite's 2 MB) halves the commit time.
  db.exec("PRAGMA cache_size=-16384");
  // Every frame updates the row of each tile it touches, and SQLite rewrites a whole row: the
  // tile's stored tree (MBs in overflow pages) is read back and compared page by page. Through
  // a memory map these reads are memory copies instead of a pread system call per page
  // (bench/mapstore_bench.cpp BM_WriterFrameOnKilometre: the commit's CPU per frame halves).
  if (mmap_bytes > 0) db.exec("PRAGMA mmap_size=" + std::to_string(mmap_bytes));
  readMeta(db);
  reader_ = std::make_unique<sql::Database>(path, read_only_ ? sql::Database::Mode::kImmutable : sql::Database::Mode::kReadWrite);
  reader_->exec("PRAGMA query_only=ON");
}

void MapStore::requireWritable() const {
  if (read_only_)
    throw Error(ErrorKind::kUnsupported, path_,
                "the map is on read-only storage: it can be queried and exported, not written");
}

MapStore::~MapStore() = default;

void MapStore::checkExisting(sql::Database& db) {
  // Nothing is written before these checks pass: a foreign or damaged file stays untouched.
  std::string check;
  try {
    check = db.scalarText("PRAGMA quick_check");
  } catch (const Error& e) {
    throw Error(ErrorKind::kCorrupt, path_, "not a readable SQLite database (" + e.message() + ")");
  }
  if (check != "ok") throw Error(ErrorKind::kCorrupt, path_, "SQLite quick_check failed: " + check);
  if (db.scalarInt("SELECT count(*) FROM sqlite_master") == 0) return;
  if (db.scalarInt("SELECT count(*) FROM sqlite_master WHERE type='table' AND name='meta'") == 0)
    throw Error(ErrorKind::kUnsupported, path_, "an SQLite database but not a semmap map (no meta table)");
  std::string magic;
  try {
    sql::Query q(db, "SELECT value FROM meta WHERE key='magic'");
    if (q.step()) magic = q.getText(0);
  } catch (const Error&) {
    magic.clear();
  }
  if (magic != kMagic) throw Error(ErrorKind::kUnsupported, path_, "an SQLite database but not a semmap map (magic)");
}

void MapStore::initialise(sql::Database& db, const StoredMeta& meta) {
  sql::Transaction tx(db);
  for (std::size_t v = 0; v < migrations().size(); ++v) migrations()[v](db);
  const std::vector<std::pair<std::string, std::string>> kv = {
      {"magic", kMagic},
      {"origin_lat_deg", formatDouble(meta.origin.lat_deg)},
      {"origin_lon_deg", formatDouble(meta.origin.lon_deg)},
      {"origin_alt_m", formatDouble(meta.origin.alt_m)},
      {"resolution_m", formatDouble(meta.resolution_m)},
      {"tile_size_m", formatDouble(meta.tile_size_m)},
      {"class_set", meta.class_set_text},
      {"model_id", meta.model_id},
      {"fusion_rule", toString(meta.fusion.rule)},
      {"fusion_max_deficit_nats", formatDouble(meta.fusion.max_deficit_nats)},
      {"fusion_min_probability", formatDouble(meta.fusion.min_probability)},
      {"created_utc", meta.created_utc},
  };
  for (const auto& [k, v] : kv) sql::Query(db, "INSERT INTO meta(key,value) VALUES(?,?)").bind(1, k).bind(2, v).run();
  db.exec("PRAGMA user_version=" + std::to_string(kSchemaVersion));
  tx.commit();
}

void MapStore::migrate(sql::Database& db, int from_version) {
  sql::Transaction tx(db);
  for (int v = from_version; v < kSchemaVersion; ++v) migrations()[static_cast<std::size_t>(v)](db);
  db.exec("PRAGMA user_version=" + std::to_string(kSchemaVersion));
  tx.commit();
}

void MapStore::readMeta(sql::Database& db) {
  std::map<std::string, std::string> kv;
  {
    sql::Query q(db, "SELECT key, value FROM meta");
    while (q.step()) kv[q.getText(0)] = q.getText(1);
  }
  const std::string where = path_ + " meta";
  meta_.origin = {parseDouble(kv, "origin_lat_deg", where), parseDouble(kv, "origin_lon_deg", where),
                  parseDouble(kv, "origin_alt_m", where)};
  meta_.resolution_m = parseDouble(kv, "resolution_m", where);
  meta_.tile_size_m = parseDouble(kv, "tile_size_m", where);
  meta_.class_set_text = kv["class_set"];
  meta_.model_id = kv["model_id"];
  meta_.fusion.rule = parseFusionRule(kv["fusion_rule"], where + " fusion_rule");
  meta_.fusion.max_deficit_nats = parseDouble(kv, "fusion_max_deficit_nats", where);
  meta_.fusion.min_probability = parseDouble(kv, "fusion_min_probability", where);
  meta_.created_utc = kv["created_utc"];
  meta_.schema_version = static_cast<int>(db.scalarInt("PRAGMA user_version"));
  std::string why;
  if (!meta_.origin.isValid() || !meta_.fusion.isValid(&why))
    throw Error(ErrorKind::kCorrupt, where, why.empty() ? "invalid origin" : why);
}

std::int64_t MapStore::findOrCreateRun(const std::string& source, const std::string& model,
                                       const std::string& started_utc) {
  requireWritable();
  sql::Transaction tx(*writer_);
  std::int64_t id = 0;
  {
    sql::Query q(*writer_, "SELECT id FROM runs WHERE source=? AND model=?");
    q.bind(1, source).bind(2, model);
    if (q.step()) id = q.getInt(0);
  }
  if (id == 0) {
    sql::Query(*writer_, "INSERT INTO runs(source,model,started_utc) VALUES(?,?,?)")
        .bind(1, source)
        .bind(2, model)
        .bind(3, started_utc)
        .run();
    id = writer_->lastInsertRowId();
  }
  tx.commit();
  return id;
}

bool MapStore::runExists(std::int64_t run_id) {
  sql::Query q(*writer_, "SELECT 1 FROM runs WHERE id=?");
  q.bind(1, run_id);
  return q.step();
}

std::optional<std::int64_t> MapStore::commitFrame(std::int64_t run_id, std::int64_t stamp_ns,
                                                  const std::string& frame_id, const std::string& pose_source,
                                                  std::int64_t points, std::span<const std::uint8_t> voxels,
                                                  std::span<const TileTouch> touches) {
  requireWritable();
  sql::Database& db = *writer_;
  sql::Transaction tx(db);
  {
    sql::Query q(db, kFrameOfSameSource);
    q.bind(1, run_id).bind(2, stamp_ns);
    if (q.step()) return std::nullopt;
  }
  sql::Query(db, "INSERT INTO frames(run_id,stamp_ns,frame_id,pose_source,points,voxels) VALUES(?,?,?,?,?,?)")
      .bind(1, run_id)
      .bind(2, stamp_ns)
      .bind(3, frame_id)
      .bind(4, pose_source)
      .bind(5, points)
      .bindBlob(6, voxels)
      .run();
  const std::int64_t seq = db.lastInsertRowId();
  for (const TileTouch& t : touches) {
    std::int64_t tile_id = 0;
    Eigen::AlignedBox3d bounds;
    {
      sql::Query q(db,
                   "INSERT INTO tiles(tx,ty,last_frame_seq,min_x,min_y,min_z,max_x,max_y,max_z) "
                   "VALUES(?1,?2,?3,?4,?5,?6,?7,?8,?9) ON CONFLICT(tx,ty) DO UPDATE SET "
                   "last_frame_seq=?3, min_x=min(min_x,?4), min_y=min(min_y,?5), min_z=min(min_z,?6), "
                   "max_x=max(max_x,?7), max_y=max(max_y,?8), max_z=max(max_z,?9) "
                   "RETURNING id,min_x,min_y,min_z,max_x,max_y,max_z");
      q.bind(1, t.key.tx).bind(2, t.key.ty).bind(3, seq);
      bindBox(q, 4, t.bounds_enu);
      if (!q.step()) throw Error(ErrorKind::kInternal, path_, "tile upsert returned no row");
      tile_id = q.getInt(0);
      bounds = boxFrom(q, 1);
    }
    upsertRtree(db, tile_id, bounds);
    sql::Query fq(db,
                  "INSERT INTO frame_tiles(tile_id,frame_seq,min_x,min_y,min_z,max_x,max_y,max_z) "
                  "VALUES(?,?,?,?,?,?,?,?)");
    fq.bind(1, tile_id).bind(2, seq);
    bindBox(fq, 3, t.bounds_enu);
    fq.run();
  }
  tx.commit();
  return seq;
}

void MapStore::writeTile(std::int64_t tile_id, std::int64_t applied_seq, std::span<const std::uint8_t> tree,
                         std::span<const std::uint8_t> stats) {
  requireWritable();
  sql::Transaction tx(*writer_);
  sql::Query(*writer_, "UPDATE tiles SET tree=?, stats=?, applied_seq=?, version=version+1 WHERE id=?")
      .bindBlob(1, tree)
      .bindBlob(2, stats)
      .bind(3, applied_seq)
      .bind(4, tile_id)
      .run();
  tx.commit();
}

std::vector<TileKey> MapStore::removeRun(std::int64_t run_id) {
  requireWritable();
  sql::Database& db = *writer_;
  sql::Transaction tx(db);
  if (!runExists(run_id)) throw Error(ErrorKind::kNotFound, "run " + std::to_string(run_id), "no such run in the map");
  std::vector<std::int64_t> tile_ids;
  {
    sql::Query q(db,
                 "SELECT DISTINCT ft.tile_id FROM frame_tiles ft JOIN frames f ON f.seq=ft.frame_seq "
                 "WHERE f.run_id=? ORDER BY ft.tile_id");
    q.bind(1, run_id);
    while (q.step()) tile_ids.push_back(q.getInt(0));
  }
  sql::Query(db, "DELETE FROM frame_tiles WHERE frame_seq IN (SELECT seq FROM frames WHERE run_id=?)").bind(1, run_id).run();
  sql::Query(db, "DELETE FROM frames WHERE run_id=?").bind(1, run_id).run();
  sql::Query(db, "DELETE FROM runs WHERE id=?").bind(1, run_id).run();
  std::vector<TileKey> reset;
  for (std::int64_t id : tile_ids) {
    TileKey key;
    {
      sql::Query q(db, "SELECT tx, ty FROM tiles WHERE id=?");
      q.bind(1, id);
      if (!q.step()) continue;
      key = {static_cast<std::int32_t>(q.getInt(0)), static_cast<std::int32_t>(q.getInt(1))};
    }
    reset.push_back(key);
    Eigen::AlignedBox3d bounds;
    std::int64_t last = 0;
    {
      sql::Query q(db,
                   "SELECT min(min_x),min(min_y),min(min_z),max(max_x),max(max_y),max(max_z),max(frame_seq),count(*) "
                   "FROM frame_tiles WHERE tile_id=?");
      q.bind(1, id);
      q.step();
      if (q.getInt(7) > 0) {
        bounds = boxFrom(q, 0);
        last = q.getInt(6);
      }
    }
    if (bounds.isEmpty()) {
      sql::Query(db, "DELETE FROM tiles WHERE id=?").bind(1, id).run();
      sql::Query(db, "DELETE FROM tile_rtree WHERE id=?").bind(1, id).run();
      continue;
    }
    sql::Query u(db,
                 "UPDATE tiles SET tree=NULL, stats=NULL, applied_seq=0, last_frame_seq=?, version=version+1, "
                 "min_x=?, min_y=?, min_z=?, max_x=?, max_y=?, max_z=? WHERE id=?");
    u.bind(1, last);
    bindBox(u, 2, bounds);
    u.bind(8, id).run();
    upsertRtree(db, id, bounds);
  }
  tx.commit();
  return reset;
}

bool MapStore::hasFrame(std::int64_t run_id, std::int64_t stamp_ns) {
  sql::Query q(*reader_, kFrameOfSameSource);
  q.bind(1, run_id).bind(2, stamp_ns);
  return q.step();
}

std::int64_t MapStore::maxFrameSeq() { return reader_->scalarInt("SELECT coalesce(max(seq),0) FROM frames"); }
std::int64_t MapStore::frameCount() { return reader_->scalarInt("SELECT count(*) FROM frames"); }

std::vector<StoredRun> MapStore::runs() {
  std::vector<StoredRun> out;
  sql::Query q(*reader_,
               "SELECT r.id, r.source, r.model, r.started_utc, (SELECT count(*) FROM frames f WHERE f.run_id=r.id) "
               "FROM runs r ORDER BY r.id");
  while (q.step()) out.push_back({q.getInt(0), q.getText(1), q.getText(2), q.getText(3), q.getInt(4)});
  return out;
}

std::vector<StoredTile> MapStore::tilesIn(const Eigen::AlignedBox3d& box) {
  std::vector<StoredTile> out;
  sql::Query q(*reader_, std::string("SELECT ") + kTileColumns +
                             " FROM tiles WHERE id IN (SELECT id FROM tile_rtree WHERE max_x>=? AND min_x<=? AND "
                             "max_y>=? AND min_y<=? AND max_z>=? AND min_z<=?)");
  q.bind(1, box.min().x()).bind(2, box.max().x()).bind(3, box.min().y()).bind(4, box.max().y());
  q.bind(5, box.min().z()).bind(6, box.max().z());
  while (q.step()) out.push_back(tileFrom(q));
  return out;
}

std::vector<StoredTile> MapStore::allTiles() {
  std::vector<StoredTile> out;
  sql::Query q(*reader_, std::string("SELECT ") + kTileColumns + ", stats FROM tiles ORDER BY tx, ty");
  while (q.step()) {
    out.push_back(tileFrom(q));
    const auto s = q.getBlob(12);
    out.back().stats.assign(s.begin(), s.end());
  }
  return out;
}

std::optional<StoredTile> MapStore::loadTile(const TileKey& key, std::int64_t up_to_seq,
                                             std::vector<StoredFrame>* replay, bool from_frames) {
  sql::Transaction snapshot(*reader_, sql::Transaction::Kind::kRead);
  std::optional<StoredTile> tile;
  {
    sql::Query q(*reader_, std::string("SELECT ") + kTileColumns + ", stats, tree FROM tiles WHERE tx=? AND ty=?");
    q.bind(1, key.tx).bind(2, key.ty);
    if (q.step()) {
      tile = tileFrom(q);
      const auto s = q.getBlob(12), t = q.getBlob(13);
      tile->stats.assign(s.begin(), s.end());
      tile->tree.assign(t.begin(), t.end());
      if (from_frames) {
        tile->tree.clear();
        tile->stats.clear();
        tile->applied_seq = 0;
      }
    }
  }
  if (tile && replay) {
    sql::Query q(*reader_,
                 "SELECT f.seq, f.voxels FROM frame_tiles ft JOIN frames f ON f.seq=ft.frame_seq "
                 "WHERE ft.tile_id=? AND ft.frame_seq>? AND ft.frame_seq<=? ORDER BY ft.frame_seq");
    q.bind(1, tile->id).bind(2, tile->applied_seq).bind(3, up_to_seq);
    while (q.step()) {
      const auto b = q.getBlob(1);
      replay->push_back({q.getInt(0), std::vector<std::uint8_t>(b.begin(), b.end())});
    }
  }
  snapshot.commit();
  return tile;
}

bool MapStore::integrityOk(std::string* report) {
  const std::string r = reader_->scalarText("PRAGMA integrity_check");
  if (report) *report = r;
  return r == "ok";
}

}  // namespace semmap

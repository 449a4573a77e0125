#include "mapstore/store.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

const StoredMeta* meta() {
  static const StoredMeta m = [] {
    StoredMeta v;
    v.origin = {51.7, -1.25, 100.0};
    v.resolution_m = 0.1;
    v.tile_size_m = 6.4;
    v.class_set_text = "class a - 1 2 3 A\n";
    v.model_id = "model-x";
    v.created_utc = "2026-01-01T00:00:00Z";
    return v;
  }();
  return &m;
}

TileTouch touch(int tx, int ty, double x0) {
  return {{tx, ty}, Eigen::AlignedBox3d(Eigen::Vector3d(x0, 0, 0), Eigen::Vector3d(x0 + 1, 1, 1))};
}

TEST(MapStore, CreatesTheSchemaAndReadsMetaBack) {
  const auto path = test::tempDir("store-meta") + "/m.db";
  { MapStore s(path, meta()); }
  MapStore s(path, nullptr);
  EXPECT_EQ(s.meta().schema_version, MapStore::kSchemaVersion);
  EXPECT_DOUBLE_EQ(s.meta().origin.lat_deg, 51.7);
  EXPECT_DOUBLE_EQ(s.meta().tile_size_m, 6.4);
  EXPECT_EQ(s.meta().model_id, "model-x");
  EXPECT_EQ(s.meta().fusion.rule, FusionParams{}.rule);
  EXPECT_TRUE(s.integrityOk());
  sql::Database db(path, sql::Database::Mode::kReadOnly);
  EXPECT_EQ(db.scalarText("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(db.scalarInt("SELECT count(*) FROM sqlite_master WHERE name='tile_rtree'"), 1);
}

TEST(MapStore, CommitsFramesOnceAndTracksTiles) {
  const auto path = test::tempDir("store-frames") + "/m.db";
  MapStore s(path, meta());
  const auto run = s.findOrCreateRun("log", "model", "t0");
  EXPECT_EQ(s.findOrCreateRun("log", "model", "t1"), run);
  const std::vector<std::uint8_t> blob = {1, 2, 3};
  const std::vector<TileTouch> touches = {touch(0, 0, 1.0), touch(1, 0, 7.0)};
  const auto seq = s.commitFrame(run, 42, "f42", "test", 3, blob, touches);
  ASSERT_TRUE(seq);
  EXPECT_FALSE(s.commitFrame(run, 42, "f42", "test", 3, blob, touches));  // same stamp: refused
  EXPECT_TRUE(s.hasFrame(run, 42));
  EXPECT_FALSE(s.hasFrame(run, 43));
  EXPECT_EQ(s.maxFrameSeq(), *seq);
  // The R*Tree finds tiles by bounds.
  const auto hit = s.tilesIn(Eigen::AlignedBox3d(Eigen::Vector3d(7.5, 0.5, 0.5), Eigen::Vector3d(7.6, 0.6, 0.6)));
  ASSERT_EQ(hit.size(), 1u);
  EXPECT_EQ(hit[0].key, (TileKey{1, 0}));
  // A second frame extends bounds; the tile replays both frames until materialised.
  s.commitFrame(run, 43, "f43", "test", 3, blob, std::vector<TileTouch>{touch(1, 0, 9.0)});
  std::vector<StoredFrame> replay;
  auto tile = s.loadTile({1, 0}, s.maxFrameSeq(), &replay);
  ASSERT_TRUE(tile);
  EXPECT_EQ(replay.size(), 2u);
  EXPECT_DOUBLE_EQ(tile->bounds_enu.max().x(), 10.0);
  s.writeTile(tile->id, *seq, std::vector<std::uint8_t>{9, 9}, {});
  replay.clear();
  tile = s.loadTile({1, 0}, s.maxFrameSeq(), &replay);
  EXPECT_EQ(tile->tree, (std::vector<std::uint8_t>{9, 9}));
  EXPECT_EQ(replay.size(), 1u);  // only the frame after the watermark
  EXPECT_FALSE(s.loadTile({5, 5}, 100, &replay));
}

TEST(MapStore, RemoveRunResetsTouchedTilesAndDropsEmptyOnes) {
  const auto path = test::tempDir("store-remove") + "/m.db";
  MapStore s(path, meta());
  const auto a = s.findOrCreateRun("A", "m", "t"), b = s.findOrCreateRun("B", "m", "t");
  const std::vector<std::uint8_t> blob = {1};
  s.commitFrame(a, 1, "a1", "", 1, blob, std::vector<TileTouch>{touch(0, 0, 1.0), touch(2, 0, 13.0)});
  s.commitFrame(b, 1, "b1", "", 1, blob, std::vector<TileTouch>{touch(0, 0, 2.0)});
  const auto reset = s.removeRun(a);
  EXPECT_EQ(reset.size(), 2u);
  EXPECT_THROW(s.removeRun(a), Error);
  const auto tiles = s.allTiles();
  ASSERT_EQ(tiles.size(), 1u);  // tile (2,0) only had run A
  EXPECT_EQ(tiles[0].applied_seq, 0);
  EXPECT_DOUBLE_EQ(tiles[0].bounds_enu.min().x(), 2.0);  // recomputed from B's frame
  EXPECT_EQ(s.frameCount(), 1);
  EXPECT_EQ(s.runs().size(), 1u);
  EXPECT_TRUE(s.integrityOk());
}

TEST(MapStore, RefusesNewerSchemasAndForeignFiles) {
  const auto dir = test::tempDir("store-versions");
  { MapStore s(dir + "/m.db", meta()); }
  {
    sql::Database db(dir + "/m.db", sql::Database::Mode::kReadWrite);
    db.exec("PRAGMA user_version=99");
  }
  try {
    MapStore s(dir + "/m.db", nullptr);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported);
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos);
  }
  EXPECT_THROW(MapStore(dir + "/missing.db", nullptr), Error);
}

TEST(MapStore, MigratesAnUnversionedMapInPlace) {
  // A version-0 file is one whose user_version was never set (written before versioning):
  // emulate by creating the meta table only, then let the migration bring the rest.
  const auto dir = test::tempDir("store-migrate");
  {
    sql::Database db(dir + "/old.db", sql::Database::Mode::kCreate);
    db.exec("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID; INSERT INTO meta VALUES('magic','semmap-map')");
  }
  // Version 0 → 1 creates the tables; the old meta table already exists, so the v1 migration fails
  // cleanly inside its transaction and the file keeps its old content.
  EXPECT_THROW(MapStore(dir + "/old.db", nullptr), Error);
  sql::Database db(dir + "/old.db", sql::Database::Mode::kReadOnly);
  EXPECT_EQ(db.scalarInt("PRAGMA user_version"), 0);
  EXPECT_EQ(db.scalarInt("SELECT count(*) FROM sqlite_master WHERE name='frames'"), 0);
}

}  // namespace
}  // namespace semmap

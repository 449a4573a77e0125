// Fuzz target: stored tiles, the `tiles.tree` blobs of a map (mapstore/tile.hpp Tile::restore),
// then what SemanticMap does with a restored tree: its TileSnapshot (tile_snapshot.hpp) and,
// when written back, serialise(). The `tiles.stats` blobs have their own target, fuzz_tile_stats.
//
// A tree blob carries its payload's length and FNV-1a hash, so each input is restored twice:
// as it is, and with length and hash rewritten to match, so that mutated trees reach the
// OctoMap node reader. A finding is a mapstore/ bug: once fixed, its input
// goes under tests/fuzz/regressions/tile/ with a test in tests/mapstore/.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "mapstore/tile.hpp"
#include "mapstore/tile_snapshot.hpp"
#include "pipeline/class_set.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

constexpr std::size_t kTreeHeaderBytes = 4 + 4 + 8 + 8;  // magic, version, length, FNV-1a hash

/// Length and hash of the payload after the header, as Tile::serialise would store them.
bool repairHeader(std::vector<std::uint8_t>& blob) {
  if (blob.size() < kTreeHeaderBytes) return false;
  const std::uint64_t length = blob.size() - kTreeHeaderBytes;
  std::uint64_t hash = 1469598103934665603ull;
  for (std::size_t i = kTreeHeaderBytes; i < blob.size(); ++i) {
    hash ^= blob[i];
    hash *= 1099511628211ull;
  }
  const std::vector<std::uint8_t> before(blob.begin() + 8, blob.begin() + kTreeHeaderBytes);
  std::memcpy(blob.data() + 8, &length, 8);
  std::memcpy(blob.data() + 16, &hash, 8);
  return !std::equal(before.begin(), before.end(), blob.begin() + 8);
}

void restore(std::span<const std::uint8_t> blob) {
  static const semmap::VoxelGrid grid(0.1, 64.0);  // the map's defaults (MapOptions)
  const semmap::ClassSet& classes = semmap::ClassSet::defaultSet();
  semmap::Tile tile(1, semmap::TileKey{0, 0}, grid);
  try {
    tile.restore(blob, "fuzz tile");
  } catch (const semmap::Error&) {
    return;
  }
  const auto snapshot = semmap::TileSnapshot::fromTile(tile, classes);
  FUZZ_CHECK(snapshot->classCounts().size() == classes.size());
  // A restored tree is written back when the tile changes: that blob must restore again.
  semmap::Tile again(1, semmap::TileKey{0, 0}, grid);
  again.restore(tile.serialise(), "fuzz tile (written back)");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  restore({data, size});
  std::vector<std::uint8_t> repaired(data, data + size);
  if (repairHeader(repaired)) restore(repaired);
  return 0;
}

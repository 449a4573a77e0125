// Fuzz target: stored tile statistics, the `tiles.stats` blobs of a map (mapstore/tile.hpp
// Tile::parseStats): counts of labelled voxels per class node, read back for map info and
// exports. Its own target so that a finding here does not stop fuzz_tile's tree reader.
// A finding is a mapstore/ bug: once fixed, its input
// goes under tests/fuzz/regressions/tile_stats/ with a test in tests/mapstore/.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mapstore/tile.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<std::int64_t> counts = semmap::Tile::parseStats({data, size});
  FUZZ_CHECK(counts.size() == size / 8);
  return 0;
}

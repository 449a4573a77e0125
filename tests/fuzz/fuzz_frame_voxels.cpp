// Fuzz target: stored frame records, the `frames.voxels` blobs of a map (mapstore/frame_voxels.hpp
// decode), replayed into a tile the way SemanticMap rebuilds a tile from its frames: free
// space (freeVoxels), Tile::apply, then the tile's first TileSnapshot.
//
// Records of version 2 end with a CRC-32 of the bytes before it, so each input is decoded
// twice: as it is, and with that CRC recomputed, so that mutated records reach the decoder.
//
// A finding is a mapstore/ bug: once fixed, its input
// goes under tests/fuzz/regressions/frame_voxels/ with a test in tests/mapstore/.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "mapstore/frame_voxels.hpp"
#include "mapstore/tile.hpp"
#include "mapstore/tile_snapshot.hpp"
#include "pipeline/class_set.hpp"
#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

constexpr std::size_t kVersionOffset = 4;  // after the u32 magic
constexpr std::size_t kChecksumBytes = 4;

/// The trailing CRC-32 of a version-2 record, as encode() would have written it.
bool repairChecksum(std::vector<std::uint8_t>& blob) {
  if (blob.size() < kVersionOffset + 1 + kChecksumBytes || blob[kVersionOffset] != 2) return false;
  const std::size_t body = blob.size() - kChecksumBytes;
  const std::uint32_t crc = semmap::crc32(std::span<const std::uint8_t>(blob.data(), body));
  if (std::memcmp(blob.data() + body, &crc, kChecksumBytes) == 0) return false;
  std::memcpy(blob.data() + body, &crc, kChecksumBytes);
  return true;
}

void replay(std::span<const std::uint8_t> blob) {
  // The map's defaults (MapOptions): 0.1 m voxels in 64 m tiles, the default fusion rule.
  static const semmap::VoxelGrid grid(0.1, 64.0);
  const semmap::ClassSet& classes = semmap::ClassSet::defaultSet();
  try {
    const semmap::FrameVoxels frame = semmap::decode(blob, "fuzz frame");
    if (frame.voxels.empty()) return;
    const auto free_voxels = semmap::freeVoxels(frame, grid.resolution_m());
    semmap::Tile tile(1, grid.tileOf(frame.voxels.front().index), grid);
    tile.apply(frame, free_voxels, semmap::FusionParams{}, classes.numLeaves(), 1);
    (void)semmap::TileSnapshot::fromTile(tile, classes);
  } catch (const semmap::Error&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  replay({data, size});
  std::vector<std::uint8_t> repaired(data, data + size);
  if (repairChecksum(repaired)) replay(repaired);
  return 0;
}

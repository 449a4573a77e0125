#pragma once
// CRC-32 as used by PNG, zlib and semmap logs (IEEE 802.3, reflected polynomial 0xEDB88320).
#include <cstdint>
#include <span>

namespace semmap {

/// CRC-32 of `bytes`, continuing from `crc` (0 to start): crc32(b, crc32(a)) == crc32(a ++ b).
std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc = 0);

}  // namespace semmap

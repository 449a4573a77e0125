#pragma once
// CRC-32 as used by PNG, zlib and semmap logs (IEEE 802.3, reflected polynomial 0xEDB88320),
// computed by zlib.
#include <cstdint>
#include <span>
#include <string_view>

namespace semmap {

/// CRC-32 of `bytes`, continuing from `crc` (0 to start): crc32(b, crc32(a)) == crc32(a ++ b).
std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc = 0);
inline std::uint32_t crc32(std::string_view bytes, std::uint32_t crc = 0) {
  return crc32({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, crc);
}

}  // namespace semmap

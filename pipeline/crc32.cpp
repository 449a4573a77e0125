#include "pipeline/crc32.hpp"

#include <zlib.h>

#include <algorithm>
#include <limits>

namespace semmap {

std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc) {
  // zlib's crc32 takes at most a uInt of bytes at a time.
  const std::uint8_t* p = bytes.data();
  std::size_t n = bytes.size();
  uLong c = crc;
  while (n > 0) {
    const std::size_t chunk = std::min<std::size_t>(n, std::numeric_limits<uInt>::max());
    c = ::crc32(c, p, static_cast<uInt>(chunk));
    p += chunk;
    n -= chunk;
  }
  return static_cast<std::uint32_t>(c);
}

}  // namespace semmap

#include "pipeline/crc32.hpp"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

namespace semmap {
namespace {

TEST(Crc32, CheckValueAndIncremental) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32({reinterpret_cast<const std::uint8_t*>(check.data()), check.size()}), 0xCBF43926u);
  EXPECT_EQ(crc32(std::span<const std::uint8_t>{}), 0u);
  // Incremental = one shot.
  const auto a = std::span(reinterpret_cast<const std::uint8_t*>(check.data()), 4);
  const auto b = std::span(reinterpret_cast<const std::uint8_t*>(check.data()) + 4, 5);
  EXPECT_EQ(crc32(b, crc32(a)), 0xCBF43926u);
}

/// The textbook bit-at-a-time CRC, independent of the table code under test.
std::uint32_t bitwiseCrc32(const std::vector<std::uint8_t>& bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (const std::uint8_t b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  return ~c;
}

TEST(Crc32, MatchesBitwiseCrcAtEveryLengthAndAlignment) {
  std::mt19937 rng(5);
  std::vector<std::uint8_t> data(300);
  for (auto& b : data) b = static_cast<std::uint8_t>(rng());
  for (std::size_t offset = 0; offset < 8; ++offset)
    for (std::size_t length = 0; offset + length <= data.size(); length += 7) {
      const std::vector<std::uint8_t> part(data.begin() + offset, data.begin() + offset + length);
      ASSERT_EQ(crc32(std::span(data).subspan(offset, length)), bitwiseCrc32(part))
          << "offset " << offset << " length " << length;
    }
  // Split anywhere: the same CRC as one call.
  for (std::size_t cut = 0; cut <= data.size(); cut += 13)
    EXPECT_EQ(crc32(std::span(data).subspan(cut), crc32(std::span(data).first(cut))), bitwiseCrc32(data));
}

}  // namespace
}  // namespace semmap

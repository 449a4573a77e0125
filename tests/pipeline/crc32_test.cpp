#include "pipeline/crc32.hpp"

#include <gtest/gtest.h>

#include <string>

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

}  // namespace
}  // namespace semmap

#include "api/base64.hpp"

#include <gtest/gtest.h>

#include <random>

namespace semmap::api {
namespace {

TEST(Base64, MatchesRfc4648Vectors) {
  const std::pair<const char*, const char*> vectors[] = {
      {"", ""}, {"f", "Zg=="}, {"fo", "Zm8="}, {"foo", "Zm9v"}, {"foob", "Zm9vYg=="}, {"fooba", "Zm9vYmE="}, {"foobar", "Zm9vYmFy"}};
  for (const auto& [plain, encoded] : vectors) {
    EXPECT_EQ(base64Encode(plain), encoded);
    EXPECT_EQ(base64Decode(encoded, 100), std::optional<std::string>(plain)) << encoded;
  }
}

TEST(Base64, RoundTripsRandomBinary) {
  std::mt19937 rng(7);
  for (std::size_t size : {1u, 2u, 3u, 255u, 4096u, 10001u}) {
    std::string bytes(size, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    EXPECT_EQ(base64Decode(base64Encode(bytes), size), bytes) << size;
  }
}

TEST(Base64, RejectsMalformedInput) {
  EXPECT_FALSE(base64Decode("Zm9", 100));        // length not a multiple of 4
  EXPECT_FALSE(base64Decode("Zm9v!A==", 100));   // outside the alphabet
  EXPECT_FALSE(base64Decode("Zg==Zm9v", 100));   // padding in the middle
  EXPECT_FALSE(base64Decode("Z===", 100));       // three padding characters
  EXPECT_FALSE(base64Decode("Zm=v", 100));       // '=' followed by data
  EXPECT_FALSE(base64Decode("Zm9v\nYmFy", 100)); // no whitespace
}

TEST(Base64, RefusesOutputBeyondTheLimitBeforeDecoding) {
  const std::string encoded = base64Encode(std::string(300, 'x'));
  EXPECT_TRUE(base64Decode(encoded, 300));
  EXPECT_FALSE(base64Decode(encoded, 299));
  EXPECT_FALSE(base64Decode(std::string(4000, 'A'), 100));
}

}  // namespace
}  // namespace semmap::api

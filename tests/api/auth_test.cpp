#include "api/auth.hpp"

#include <gtest/gtest.h>

namespace semmap::api {
namespace {

TEST(ConstantTimeEquals, MatchesOnlyIdenticalStrings) {
  EXPECT_TRUE(constantTimeEquals("s3cret-token", "s3cret-token"));
  EXPECT_FALSE(constantTimeEquals("s3cret-token", "s3cret-tokem"));
  EXPECT_FALSE(constantTimeEquals("s3cret-token", "s3cret-token-longer"));
  EXPECT_FALSE(constantTimeEquals("s3cret-token", "s3cret"));
  EXPECT_FALSE(constantTimeEquals("s3cret-token", ""));
  // A prefix padded with NULs must not pass the length-independent loop.
  EXPECT_FALSE(constantTimeEquals(std::string_view("ab\0", 3), "ab"));
}

TEST(BearerToken, ParsesSchemeCaseInsensitivelyAndRejectsOthers) {
  EXPECT_EQ(bearerToken("Bearer abc"), std::optional<std::string_view>("abc"));
  EXPECT_EQ(bearerToken("bearer   abc  "), std::optional<std::string_view>("abc"));
  EXPECT_FALSE(bearerToken("Basic abc"));
  EXPECT_FALSE(bearerToken("Bearer"));
  EXPECT_FALSE(bearerToken("Bearer "));
  EXPECT_FALSE(bearerToken("Bearer a b"));
  EXPECT_FALSE(bearerToken(""));
}

TEST(CheckBearer, DistinguishesDisabledMissingWrongAllowed) {
  EXPECT_EQ(checkBearer("Bearer t0k", ""), AuthResult::kDisabled);
  EXPECT_EQ(checkBearer("", "t0k"), AuthResult::kMissing);
  EXPECT_EQ(checkBearer("Basic t0k", "t0k"), AuthResult::kMissing);
  EXPECT_EQ(checkBearer("Bearer t0x", "t0k"), AuthResult::kWrong);
  EXPECT_EQ(checkBearer("Bearer t0k", "t0k"), AuthResult::kAllowed);
}

}  // namespace
}  // namespace semmap::api

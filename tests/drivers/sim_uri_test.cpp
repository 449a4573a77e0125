#include "drivers/sim/uri.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::sim {
namespace {

using ::semmap::test::errorOf;

TEST(SimUri, ParsesTypedValues) {
  UriQuery q("sim:street?frames=20&length_m=12.5&seed=18446744073709551615&flag=off&mode=b&origin=51.7,-1.25,60",
             "street");
  EXPECT_EQ(q.integer("frames", 1, 100), 20);
  EXPECT_DOUBLE_EQ(*q.number("length_m", 0.0, 100.0), 12.5);
  EXPECT_EQ(*q.unsignedInteger("seed"), 18446744073709551615ull);
  EXPECT_EQ(q.boolean("flag"), false);
  EXPECT_EQ(q.choice("mode", {"a", "b"}), "b");
  const auto origin = q.geoPoint("origin");
  ASSERT_TRUE(origin);
  EXPECT_DOUBLE_EQ(origin->lat_deg, 51.7);
  EXPECT_DOUBLE_EQ(origin->lon_deg, -1.25);
  EXPECT_DOUBLE_EQ(origin->alt_m, 60.0);
  EXPECT_FALSE(q.number("absent", 0.0, 1.0));
  EXPECT_NO_THROW(q.rejectUnknown("..."));
}

TEST(SimUri, BareSchemeHasNoParameters) {
  UriQuery q("sim:street", "street");
  EXPECT_FALSE(q.integer("frames", 1, 10));
  EXPECT_NO_THROW(q.rejectUnknown(""));
  EXPECT_NO_THROW(UriQuery("sim:street?", "street"));
}

TEST(SimUri, OtherSchemesAreUnsupported) {
  EXPECT_EQ(errorOf([] { UriQuery("sim:target?x=1", "street"); }).kind(), ErrorKind::kUnsupported);
  EXPECT_EQ(errorOf([] { UriQuery("sim:streets", "street"); }).kind(), ErrorKind::kUnsupported);
  EXPECT_EQ(errorOf([] { UriQuery("/data/kitti", "street"); }).kind(), ErrorKind::kUnsupported);
}

TEST(SimUri, MalformedPairsNameTheKey) {
  const Error no_value = errorOf([] { UriQuery("sim:street?frames", "street"); });
  EXPECT_EQ(no_value.kind(), ErrorKind::kInvalidArgument);
  EXPECT_EQ(no_value.where(), "frames");
  EXPECT_EQ(errorOf([] { UriQuery("sim:street?frames=", "street"); }).where(), "frames");
  EXPECT_EQ(errorOf([] { UriQuery("sim:street?frames=1&frames=2", "street"); }).where(), "frames");
}

TEST(SimUri, BadNumbersNameTheKey) {
  for (const char* bad : {"1O", "", "1e999", "nan", "0x10", " 5", "5 "}) {
    UriQuery q(std::string("sim:street?speed_mps=") + (std::string(bad).empty() ? "x" : bad), "street");
    const Error e = errorOf([&] { q.number("speed_mps", 0.0, 100.0); });
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << bad;
    EXPECT_EQ(e.where(), "speed_mps") << bad;
  }
  UriQuery q("sim:street?frames=2.5&beams=999&seed=-1&flag=maybe&mode=c&origin=95,0,0", "street");
  EXPECT_EQ(errorOf([&] { q.integer("frames", 1, 10); }).where(), "frames");
  const Error range = errorOf([&] { q.integer("beams", 1, 256); });
  EXPECT_EQ(range.where(), "beams");
  EXPECT_NE(range.message().find("[1, 256]"), std::string::npos) << range.message();
  EXPECT_EQ(errorOf([&] { q.unsignedInteger("seed"); }).where(), "seed");
  EXPECT_EQ(errorOf([&] { q.boolean("flag"); }).where(), "flag");
  EXPECT_EQ(errorOf([&] { q.choice("mode", {"a", "b"}); }).where(), "mode");
  EXPECT_EQ(errorOf([&] { q.geoPoint("origin"); }).where(), "origin");
}

TEST(SimUri, UnknownKeysAreRejected) {
  UriQuery q("sim:street?frames=3&colour=red", "street");
  q.integer("frames", 1, 10);
  const Error e = errorOf([&] { q.rejectUnknown("frames"); });
  EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
  EXPECT_EQ(e.where(), "colour");
  EXPECT_NE(e.message().find("frames"), std::string::npos) << "lists the valid keys: " << e.message();
}

}  // namespace
}  // namespace semmap::sim

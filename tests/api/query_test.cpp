#include "api/query.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

using Params = std::multimap<std::string, std::string>;

/// Runs f, expects an Error naming `field`, returns its message.
template <class F>
std::string errorOf(F f, const std::string& field) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_EQ(e.where(), field) << e.what();
    return e.message();
  }
  ADD_FAILURE() << "no error for field " << field;
  return "";
}

// A flat-earth stand-in for the map's georeferencing: 1e-5 degrees = 1 m.
const GeoToEnu kToEnu = [](const GeoPoint& p) {
  return Eigen::Vector3d((p.lon_deg - 10.0) * 1e5, (p.lat_deg - 50.0) * 1e5, p.alt_m - 100.0);
};

TEST(ParseFiniteNumber, AcceptsDecimalsOnly) {
  EXPECT_EQ(parseFiniteNumber("1.5"), 1.5);
  EXPECT_EQ(parseFiniteNumber("-3e2"), -300.0);
  for (const char* bad : {"", "nan", "NaN", "inf", "-inf", "1e999", "0x10", " 1", "1 ", "1,5", "+1", "1.5abc"})
    EXPECT_FALSE(parseFiniteNumber(bad)) << bad;
}

TEST(QueryReader, ReadsNumbersWithRangesAndRejectsDuplicates) {
  const Params p{{"k", "5"}, {"d", "2.5"}, {"dup", "1"}, {"dup", "2"}, {"big", "7"}};
  QueryReader q(p);
  EXPECT_EQ(q.integer("k", 1, 10), 5);
  EXPECT_EQ(q.number("d", {0, 10}), 2.5);
  EXPECT_FALSE(q.number("absent"));
  EXPECT_NE(errorOf([&] { q.number("dup"); }, "dup").find("2 times"), std::string::npos);
  EXPECT_NE(errorOf([&] { q.integer("big", 1, 5); }, "big").find("between 1 and 5"), std::string::npos);
  EXPECT_NE(errorOf([&] { q.requiredNumber("missing"); }, "missing").find("required"), std::string::npos);
}

TEST(QueryReader, IntegersMustBeIntegers) {
  const Params p{{"k", "2.5"}};
  QueryReader q(p);
  errorOf([&] { q.integer("k", 1, 10); }, "k");
}

TEST(QueryReader, UnknownClassListsTheValidOnes) {
  const Params p{{"class", "pavment"}, {"ok", "wall"}};
  QueryReader q(p);
  EXPECT_EQ(q.classId("ok", ClassSet::defaultSet()), ClassSet::defaultSet().find("wall"));
  const std::string message = errorOf([&] { q.classId("class", ClassSet::defaultSet()); }, "class");
  EXPECT_NE(message.find("pavment"), std::string::npos);
  EXPECT_NE(message.find("pavement"), std::string::npos);
  EXPECT_NE(message.find("vehicle"), std::string::npos);
}

TEST(QueryReader, ChoiceListsTheAllowedValues) {
  const Params p{{"format", "tiff"}};
  QueryReader q(p);
  const std::string message = errorOf([&] { q.choice("format", {"png", "pgm"}); }, "format");
  EXPECT_NE(message.find("png, pgm"), std::string::npos);
}

TEST(QueryReader, RejectsParametersNobodyAskedFor) {
  const Params p{{"x", "1"}, {"max_dist", "3"}};
  QueryReader q(p);
  q.number("x");
  q.number("max_distance_m");
  const std::string message = errorOf([&] { q.rejectUnread(); }, "max_dist");
  EXPECT_NE(message.find("max_distance_m"), std::string::npos);
}

TEST(QueryReader, NumberListsNeedTheRightCount) {
  const Params p{{"a", "1,2,3,4"}, {"b", "1,2"}, {"c", "1,,2,3"}, {"d", "1,2,3,4,5,6,7"}};
  QueryReader q(p);
  EXPECT_EQ(q.numberList("a", 4, 6)->size(), 4u);
  errorOf([&] { q.numberList("b", 4, 6); }, "b");
  errorOf([&] { q.numberList("c", 4, 6); }, "c");
  errorOf([&] { q.numberList("d", 4, 6); }, "d");
}

TEST(ReadPosition, TakesEnuWithDefaultZ) {
  const Params p{{"x", "3"}, {"y", "-4"}};
  QueryReader q(p);
  EXPECT_TRUE(readPosition(q, kToEnu)->isApprox(Eigen::Vector3d(3, -4, 0)));
}

TEST(ReadPosition, ConvertsWgs84) {
  const Params p{{"lat", "50.0001"}, {"lon", "10.0002"}, {"alt", "101"}};
  QueryReader q(p);
  EXPECT_TRUE(readPosition(q, kToEnu)->isApprox(Eigen::Vector3d(20, 10, 1), 1e-6));
}

TEST(ReadPosition, WithoutAltitudeStaysAtOriginHeight) {
  const Params p{{"lat", "50.0001"}, {"lon", "10.0002"}};
  QueryReader q(p);
  EXPECT_DOUBLE_EQ(readPosition(q, kToEnu)->z(), 0.0);
}

TEST(ReadPosition, RefusesMixedMissingAndOutOfRange) {
  {
    const Params p{{"x", "1"}, {"y", "2"}, {"lat", "50"}};
    QueryReader q(p);
    EXPECT_NE(errorOf([&] { readPosition(q, kToEnu); }, "lat").find("conflicts"), std::string::npos);
  }
  {
    const Params p{{"x", "1"}};
    QueryReader q(p);
    errorOf([&] { readPosition(q, kToEnu); }, "y");
  }
  {
    const Params p{{"lat", "91"}, {"lon", "0"}};
    QueryReader q(p);
    errorOf([&] { readPosition(q, kToEnu); }, "lat");
  }
  {
    const Params p{};
    QueryReader q(p);
    errorOf([&] { readPosition(q, kToEnu); }, "x");
    EXPECT_FALSE(readPosition(q, kToEnu, /*required=*/false));
  }
}

TEST(ReadBox, ReadsEnuWithAndWithoutHeights) {
  {
    const Params p{{"bbox", "0,1,10,11"}};
    QueryReader q(p);
    const auto box = readBox(q, kToEnu);
    EXPECT_TRUE(box.min().isApprox(Eigen::Vector3d(0, 1, -1000)));
    EXPECT_TRUE(box.max().isApprox(Eigen::Vector3d(10, 11, 1000)));
  }
  {
    const Params p{{"bbox", "0,1,10,11,-2,5"}};
    QueryReader q(p);
    const auto box = readBox(q, kToEnu);
    EXPECT_DOUBLE_EQ(box.min().z(), -2);
    EXPECT_DOUBLE_EQ(box.max().z(), 5);
  }
}

TEST(ReadBox, ConvertsWgs84CornersInGeoJsonOrder) {
  const Params p{{"bbox_wgs84", "10.0001,50.0001,10.0003,50.0002"}};
  QueryReader q(p);
  const auto box = readBox(q, kToEnu);
  EXPECT_NEAR(box.min().x(), 10, 1e-6);
  EXPECT_NEAR(box.min().y(), 10, 1e-6);
  EXPECT_NEAR(box.max().x(), 30, 1e-6);
  EXPECT_NEAR(box.max().y(), 20, 1e-6);
}

TEST(ReadBox, RefusesInvertedOversizedAndConflictingBoxes) {
  for (const char* bad : {"10,0,0,10", "0,0,10,10,5,1", "0,0,10,10,1", "0,0,5000,10"}) {
    const Params p{{"bbox", bad}};
    QueryReader q(p);
    errorOf([&] { readBox(q, kToEnu); }, "bbox");
  }
  const Params both{{"bbox", "0,0,1,1"}, {"bbox_wgs84", "10,50,10.1,50.1"}};
  QueryReader q(both);
  errorOf([&] { readBox(q, kToEnu); }, "bbox_wgs84");
}

}  // namespace
}  // namespace semmap::api

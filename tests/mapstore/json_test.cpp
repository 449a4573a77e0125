#include "mapstore/json.hpp"

#include <gtest/gtest.h>

namespace semmap {
namespace {

TEST(Json, EncodesHitsInTheApiShape) {
  VoxelHit h;
  h.enu = Eigen::Vector3d(1.25, -2.5, 0.05);
  h.wgs84 = {51.5, -1.25, 110.0};
  h.cls = ClassId(1);
  h.confidence = 0.75f;
  h.observations = 12;
  h.distance_m = 3.5;
  EXPECT_EQ(hitsToJson({h}, ClassSet::defaultSet()),
            "{\"results\":[{\"class\":\"pavement\",\"enu\":[1.25,-2.5,0.05],\"wgs84\":[51.5,-1.25,110],"
            "\"distance_m\":3.5,\"confidence\":0.75,\"observations\":12}]}");
  EXPECT_EQ(hitsToJson({}, ClassSet::defaultSet()), "{\"results\":[]}");
}

TEST(Json, QuotesAndNumbers) {
  EXPECT_EQ(jsonQuote("a\"b\\c\n\x01"), "\"a\\\"b\\\\c\\n\\u0001\"");
  EXPECT_EQ(jsonNumber(0.1), "0.1");
  EXPECT_EQ(jsonNumber(std::nan("")), "null");
}

TEST(Json, EncodesDescriptionAndInfo) {
  PlaceDescription d;
  d.text = "Pavement and Brick wall";
  d.voxels = 10;
  d.fractions = {{ClassId(1), 0.6}, {ClassId(4), 0.4}};
  EXPECT_EQ(describeToJson(d, ClassSet::defaultSet()),
            "{\"text\":\"Pavement and Brick wall\",\"voxels\":10,\"fractions\":[{\"class\":\"pavement\",\"display_name\":"
            "\"Pavement\",\"fraction\":0.6},{\"class\":\"brick_wall\",\"display_name\":\"Brick wall\",\"fraction\":0.4}]}");
  MapInfo mi;
  mi.runs.push_back({1, "log", "m", "t", 3});
  mi.class_voxel_counts = {{"tarmac", 5}};
  const std::string j = infoToJson(mi);
  EXPECT_NE(j.find("\"bounds_enu\":null"), std::string::npos);
  EXPECT_NE(j.find("\"class_voxel_counts\":{\"tarmac\":5}"), std::string::npos);
  EXPECT_NE(j.find("\"runs\":[{\"id\":1,\"source\":\"log\""), std::string::npos);
}

}  // namespace
}  // namespace semmap

#include "api/json_codec.hpp"

#include <gtest/gtest.h>

namespace semmap::api {
namespace {

const ClassSet& cs() { return ClassSet::defaultSet(); }

TEST(HitJson, HasTheDocumentedFields) {
  VoxelHit h;
  h.enu = {1.5, -2.0, 0.05};
  h.wgs84 = {51.7, -1.2, 110.05};
  h.cls = *cs().find("pavement");
  h.confidence = 0.75f;
  h.observations = 12;
  h.distance_m = 2.5;
  const auto j = hitJson(h, cs());
  EXPECT_EQ(j["class"], "pavement");
  EXPECT_EQ(j["enu"], nlohmann::json::array({1.5, -2.0, 0.05}));
  EXPECT_EQ(j["wgs84"][0], 51.7);
  EXPECT_EQ(j["distance_m"], 2.5);
  EXPECT_FLOAT_EQ(j["confidence"].get<float>(), 0.75f);
  EXPECT_EQ(j["observations"], 12);
}

TEST(ClassesJson, ListsNodesWithParentsAndMetaClasses) {
  const auto j = classesJson(cs());
  ASSERT_EQ(j["classes"].size(), cs().size());
  const auto& brick = j["classes"][cs().find("brick_wall")->value];
  EXPECT_EQ(brick["parent"], "wall");
  EXPECT_EQ(brick["leaf"], true);
  EXPECT_EQ(brick["color"].get<std::string>().size(), 7u);
  EXPECT_TRUE(j["classes"][cs().find("wall")->value]["parent"].is_null());
  EXPECT_FALSE(j["meta_classes"].empty());
}

TEST(MapInfoJson, EmptyMapHasNullBounds) {
  MapInfo info;
  info.origin = {51.7, -1.2, 100};
  info.resolution_m = 0.1;
  const auto j = mapInfoJson(info, cs());
  EXPECT_TRUE(j["bounds"].is_null());
  EXPECT_EQ(j["origin"]["lat_deg"], 51.7);
  EXPECT_EQ(j["classes"].size(), cs().size());
}

TEST(MapInfoJson, CarriesBoundsCountsAndRuns) {
  MapInfo info;
  info.bounds_enu = Eigen::AlignedBox3d(Eigen::Vector3d(-1, -2, -3), Eigen::Vector3d(4, 5, 6));
  info.class_voxel_counts = {{"tarmac", 10}, {"pavement", 4}};
  info.runs.push_back(RunInfo{3, "sim:street", "m.smm", "2026-01-01T00:00:00Z", 42});
  const auto j = mapInfoJson(info, cs());
  EXPECT_EQ(j["bounds"]["min_enu"], nlohmann::json::array({-1.0, -2.0, -3.0}));
  EXPECT_EQ(j["counts"]["tarmac"], 10);
  EXPECT_EQ(j["runs"][0]["frames"], 42);
}

TEST(DescribeJson, KeepsTheOrderOfFractions) {
  PlaceDescription p;
  p.text = "Pavement and Brick wall";
  p.fractions = {{*cs().find("pavement"), 0.6}, {*cs().find("brick_wall"), 0.4}};
  p.voxels = 100;
  const auto j = describeJson(p, cs());
  EXPECT_EQ(j["description"], "Pavement and Brick wall");
  EXPECT_EQ(j["classes"][0]["class"], "pavement");
  EXPECT_EQ(j["classes"][1]["display_name"], "Brick wall");
}

TEST(FrameStatusJson, ShowsLabelsWhenKnown) {
  FrameStatus s;
  s.id = "h7";
  s.state = FrameState::kFused;
  s.labels = LabelSummary{100, 60, {{"tarmac", 40}, {"pavement", 20}}, {{"planes", 12.5}}};
  const auto j = frameStatusJson(s);
  EXPECT_EQ(j["status"], "fused");
  EXPECT_EQ(j["labels"]["points_labelled"], 60);
  EXPECT_EQ(j["labels"]["class_counts"]["tarmac"], 40);
  EXPECT_FALSE(j.contains("error"));
}

TEST(CostmapJson, TheTextEncoderWritesTheSameDocument) {
  Costmap c;
  c.width = 4;
  c.height = 2;
  c.resolution_m = 0.25;
  c.origin_enu = Eigen::Vector2d(-3.5, 12.25);
  c.cells = {0, 9, 10, 99, 100, 254, 255, 7};
  EXPECT_EQ(costmapJsonText(c), dump(costmapJson(c)));
  c.cells.clear();
  c.width = c.height = 0;
  EXPECT_EQ(costmapJsonText(c), dump(costmapJson(c)));
}

TEST(Dump, NeverThrowsOnInvalidUtf8) {
  EXPECT_NO_THROW(dump(nlohmann::json{{"x", std::string("\xff\xfe")}}));
}

}  // namespace
}  // namespace semmap::api

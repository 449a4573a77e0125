#include "drivers/label_maps.hpp"

#include <gtest/gtest.h>

namespace semmap {
namespace {

ClassId id(const char* name) { return ClassSet::defaultSet().find(name).value(); }

TEST(LabelMaps, SemanticKittiFollowsDesign) {
  for (const std::uint32_t s : {40u, 44u, 60u}) EXPECT_EQ(semanticKittiClass(s), id("tarmac")) << s;
  EXPECT_EQ(semanticKittiClass(48), id("pavement"));
  EXPECT_EQ(semanticKittiClass(72), id("grass"));
  for (const std::uint32_t s : {50u, 52u}) EXPECT_EQ(semanticKittiClass(s), id("wall")) << s;
  EXPECT_FALSE(ClassSet::defaultSet().info(id("wall")).is_leaf);  // building's material is unknown
  for (const std::uint32_t s : {70u, 71u}) EXPECT_EQ(semanticKittiClass(s), id("foliage")) << s;
  for (const std::uint32_t s : {10u, 13u, 15u, 16u, 18u, 20u, 252u, 256u, 257u, 258u, 259u})
    EXPECT_EQ(semanticKittiClass(s), id("vehicle")) << s;
  for (const std::uint32_t s : {0u, 1u, 99u, 11u, 30u, 31u, 32u, 49u, 51u, 80u, 81u, 253u, 254u, 255u, 12345u})
    EXPECT_EQ(semanticKittiClass(s), kIgnored) << s;
  EXPECT_TRUE(isSemanticKittiId(51));
  EXPECT_FALSE(isSemanticKittiId(12345));
  EXPECT_FALSE(isSemanticKittiId(2));
}

TEST(LabelMaps, CamvidIds) {
  EXPECT_EQ(camvidClass(3), id("tarmac"));
  EXPECT_EQ(camvidClass(4), id("pavement"));
  EXPECT_EQ(camvidClass(1), id("wall"));
  EXPECT_EQ(camvidClass(5), id("foliage"));
  EXPECT_EQ(camvidClass(8), id("vehicle"));
  for (const int ignored : {0, 2, 6, 7, 9, 10, 11}) EXPECT_EQ(camvidClass(ignored), kIgnored) << ignored;
  EXPECT_FALSE(camvidClass(12));
  EXPECT_FALSE(camvidClass(-1));
  EXPECT_FALSE(camvidClass(255));
}

TEST(LabelMaps, CamvidPalette) {
  EXPECT_EQ(camvidPaletteClass({128, 64, 128}), id("tarmac"));
  EXPECT_EQ(camvidPaletteClass({0, 0, 192}), id("pavement"));
  EXPECT_EQ(camvidPaletteClass({128, 0, 0}), id("wall"));
  EXPECT_EQ(camvidPaletteClass({128, 128, 0}), id("foliage"));
  EXPECT_EQ(camvidPaletteClass({64, 0, 128}), id("vehicle"));
  EXPECT_EQ(camvidPaletteClass({0, 0, 0}), kIgnored);
  EXPECT_EQ(camvidPaletteClass({128, 128, 128}), kIgnored);  // sky
  EXPECT_FALSE(camvidPaletteClass({1, 2, 3}));
}

TEST(LabelMaps, KittiObjectTypes) {
  for (const char* type : {"Car", "Van", "Truck"}) EXPECT_EQ(kittiObjectClass(type), id("vehicle")) << type;
  for (const char* type : {"Pedestrian", "Cyclist", "Tram", "Misc", "Person_sitting", "DontCare", "car"})
    EXPECT_EQ(kittiObjectClass(type), kIgnored) << type;
}

}  // namespace
}  // namespace semmap

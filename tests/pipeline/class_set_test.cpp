#include "pipeline/class_set.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

TEST(ClassSet, DefaultTaxonomyHasTheTenLeavesOfTable1) {
  const auto& cs = ClassSet::defaultSet();
  EXPECT_EQ(cs.numLeaves(), 10u);
  EXPECT_EQ(cs.size(), 13u);
  EXPECT_EQ(cs.info(ClassId(0)).name, "tarmac");
  EXPECT_EQ(cs.info(ClassId(9)).name, "vehicle");
  EXPECT_EQ(cs.groundLeaves().size(), 4u);
  EXPECT_EQ(cs.nonGroundLeaves().size(), 6u);
  EXPECT_TRUE(cs.info(*cs.find("grass")).is_ground);
  EXPECT_FALSE(cs.info(*cs.find("vehicle")).is_ground);
}

TEST(ClassSet, CoversWalksUpTheTree) {
  const auto& cs = ClassSet::defaultSet();
  const ClassId wall = *cs.find("wall"), brick = *cs.find("brick_wall"), grass = *cs.find("grass");
  EXPECT_TRUE(cs.covers(wall, brick));
  EXPECT_TRUE(cs.covers(brick, brick));
  EXPECT_FALSE(cs.covers(wall, grass));
  EXPECT_FALSE(cs.covers(brick, wall));
  EXPECT_FALSE(cs.covers(kIgnored, brick));
}

TEST(ClassSet, MetaViewIsTable7) {
  const auto& cs = ClassSet::defaultSet();
  const std::vector<std::string> expected = {"tarmac_paved", "dirt_path", "grass", "textured_wall",
                                             "smooth_wall", "foliage", "vehicle"};
  EXPECT_EQ(cs.metaViewNames(), expected);
  EXPECT_EQ(cs.metaViewIndex(*cs.find("pavement")), 0);
  EXPECT_EQ(cs.metaViewIndex(*cs.find("tarmac")), 0);
  EXPECT_EQ(cs.metaViewIndex(*cs.find("stone_wall")), 3);
  EXPECT_EQ(cs.metaViewIndex(*cs.find("vehicle")), 6);
  EXPECT_EQ(cs.metaViewIndex(*cs.find("wall")), -1);
}

TEST(ClassSet, WriteParseRoundTrip) {
  std::stringstream ss;
  ClassSet::defaultSet().write(ss);
  const ClassSet back = ClassSet::parse(ss, "roundtrip");
  EXPECT_TRUE(back == ClassSet::defaultSet());
}

TEST(ClassSet, MalformedInputNamesTheLine) {
  const char* bad[] = {
      "class a - 1 2\n",                         // missing colour component
      "class a - 1 2 300 A\n",                   // out of range
      "class a zzz 1 2 3 A\n",                   // unknown parent
      "class a - 1 2 3 A\nclass a - 1 2 3 B\n",  // duplicate
      "klass a - 1 2 3 A\n",                     // unknown kind
      "",                                        // empty
      "class r - 1 1 1 R\nclass a r 1 1 1 A\n",  // leaf after inner node
      "class a b 1 1 1 A\nclass b a 1 1 1 B\n",  // cycle
  };
  for (const char* text : bad) {
    std::istringstream in(text);
    try {
      ClassSet::parse(in, "bad.txt");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kCorrupt);
      EXPECT_NE(std::string(e.what()).find("bad.txt"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace semmap

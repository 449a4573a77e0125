#include "mapstore/regions.hpp"

#include <gtest/gtest.h>

namespace semmap {
namespace {

double polygonArea(const CellPolygon& p) {
  double a = 0;
  for (const auto& r : p.rings) a += signedArea(r);
  return a;
}

TEST(Regions, MergesCellsIntoOneRectangle) {
  std::vector<Eigen::Vector2i> cells;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 3; ++j) cells.emplace_back(i, j);
  const auto polys = traceRegions(cells);
  ASSERT_EQ(polys.size(), 1u);
  ASSERT_EQ(polys[0].rings.size(), 1u);
  EXPECT_EQ(polys[0].rings[0].size(), 5u);  // four corners, closed
  EXPECT_EQ(polys[0].rings[0].front(), polys[0].rings[0].back());
  EXPECT_DOUBLE_EQ(signedArea(polys[0].rings[0]), 15.0);  // counter-clockwise
}

TEST(Regions, KeepsHolesClockwise) {
  std::vector<Eigen::Vector2i> cells;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (!(i == 1 && j == 1)) cells.emplace_back(i, j);
  const auto polys = traceRegions(cells);
  ASSERT_EQ(polys.size(), 1u);
  ASSERT_EQ(polys[0].rings.size(), 2u);
  EXPECT_DOUBLE_EQ(signedArea(polys[0].rings[0]), 9.0);
  EXPECT_DOUBLE_EQ(signedArea(polys[0].rings[1]), -1.0);
  EXPECT_DOUBLE_EQ(polygonArea(polys[0]), 8.0);
}

TEST(Regions, CornerTouchingCellsStaySeparate) {
  const auto polys = traceRegions({{0, 0}, {1, 1}, {1, 1}});
  ASSERT_EQ(polys.size(), 2u);
  for (const auto& p : polys) EXPECT_DOUBLE_EQ(polygonArea(p), 1.0);
}

TEST(Regions, AreaIsPreservedForIrregularShapes) {
  std::vector<Eigen::Vector2i> cells;
  for (int i = -10; i < 10; ++i)
    for (int j = -10; j < 10; ++j)
      if ((i * i + j * j) % 7 != 3) cells.emplace_back(i, j);
  double total = 0;
  for (const auto& p : traceRegions(cells)) total += polygonArea(p);
  EXPECT_DOUBLE_EQ(total, double(cells.size()));
}

}  // namespace
}  // namespace semmap

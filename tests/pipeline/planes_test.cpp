#include "pipeline/planes.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace semmap {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  const double c = std::min(1.0, std::abs(static_cast<double>(a.normalized().dot(b.normalized()))));
  return std::acos(c) * 180.0 / kPi;
}

/// Points sampled uniformly on a rectangle through `origin` spanned by unit `u`, `v`, with
/// Gaussian noise along the normal.
void addRectangle(std::vector<Eigen::Vector3f>& out, const Eigen::Vector3f& origin, const Eigen::Vector3f& u,
                  const Eigen::Vector3f& v, float len_u, float len_v, int n, float noise_m, std::mt19937& rng) {
  std::uniform_real_distribution<float> a(0, len_u), b(0, len_v);
  std::normal_distribution<float> e(0, noise_m);
  const Eigen::Vector3f normal = u.cross(v).normalized();
  for (int i = 0; i < n; ++i) out.push_back(origin + a(rng) * u + b(rng) * v + e(rng) * normal);
}

PointMatrix toMatrix(const std::vector<Eigen::Vector3f>& pts) {
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 4);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) << pts[i].transpose(), 0.5f;
  return m;
}

std::vector<std::uint32_t> allRows(const PointMatrix& m) {
  std::vector<std::uint32_t> rows(static_cast<std::size_t>(m.rows()));
  std::iota(rows.begin(), rows.end(), 0u);
  return rows;
}

/// The patch holding the most points.
const PlanePatch& largest(const PlaneSegmentation& seg) {
  return *std::max_element(seg.patches.begin(), seg.patches.end(),
                           [](const PlanePatch& a, const PlanePatch& b) { return a.indices.size() < b.indices.size(); });
}

TEST(Planes, TiltedPlaneNormalRecoveredWithinOneDegree) {
  std::mt19937 rng(7);
  for (const auto& [roll, pitch] : {std::pair{0.0, 0.0}, {20.0, 10.0}, {-35.0, 50.0}, {80.0, 5.0}}) {
    const Eigen::Matrix3f R = (Eigen::AngleAxisf(static_cast<float>(roll * kPi / 180), Eigen::Vector3f::UnitX()) *
                               Eigen::AngleAxisf(static_cast<float>(pitch * kPi / 180), Eigen::Vector3f::UnitY()))
                                  .toRotationMatrix();
    std::vector<Eigen::Vector3f> pts;
    addRectangle(pts, Eigen::Vector3f(2, -3, -1), R.col(0), R.col(1), 6, 6, 4000, 0.01f, rng);
    const PlaneSegmentation seg = segmentPlanes(toMatrix(pts), PlaneOptions{});
    ASSERT_FALSE(seg.patches.empty()) << "roll " << roll << " pitch " << pitch;
    EXPECT_LT(angleDeg(largest(seg).normal, R.col(2)), 1.0) << "roll " << roll << " pitch " << pitch;
    EXPECT_NEAR(largest(seg).normal.norm(), 1.0f, 1e-5f);
  }
}

TEST(Planes, MergingJoinsCoplanarNeighboursIntoOnePatch) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3f> pts;
  // 10 m × 8 m of floor spans ~80 cells: merging must make it one patch.
  addRectangle(pts, Eigen::Vector3f(0.3f, 0.2f, -1.7f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 10, 8,
               8000, 0.01f, rng);
  const PlaneSegmentation seg = segmentPlanes(toMatrix(pts), PlaneOptions{});
  ASSERT_EQ(seg.patches.size(), 1u);
  EXPECT_GT(seg.patches[0].indices.size(), 0.97 * static_cast<double>(pts.size()));
  EXPECT_GT(seg.cells_planar, 50u);
}

TEST(Planes, MergingKeepsWallAndFloorApart) {
  std::mt19937 rng(5);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(0, 0, 0), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 6, 6, 5000, 0.01f,
               rng);
  const std::size_t n_floor = pts.size();
  // The wall stands on the floor's edge x = 6: the cells along the corner hold both.
  addRectangle(pts, Eigen::Vector3f(6, 0, 0), Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitZ(), 6, 3, 3000, 0.01f,
               rng);
  const PlaneSegmentation seg = segmentPlanes(toMatrix(pts), PlaneOptions{});
  ASSERT_GE(seg.patches.size(), 2u);
  int floors = 0, walls = 0;
  for (const auto& p : seg.patches) {
    std::size_t from_floor = 0;
    for (const auto r : p.indices) from_floor += r < n_floor;
    const double floor_frac = static_cast<double>(from_floor) / static_cast<double>(p.indices.size());
    // Every patch is one surface, never a mix.
    EXPECT_TRUE(floor_frac > 0.98 || floor_frac < 0.02) << "patch mixes floor and wall: " << floor_frac;
    if (floor_frac > 0.98 && angleDeg(p.normal, Eigen::Vector3f::UnitZ()) < 2) ++floors;
    if (floor_frac < 0.02 && angleDeg(p.normal, Eigen::Vector3f::UnitX()) < 2) ++walls;
  }
  EXPECT_EQ(floors, 1);
  EXPECT_EQ(walls, 1);
}

TEST(Planes, MlesacRobustToThirtyPercentOutliers) {
  std::mt19937 rng(11);
  std::vector<Eigen::Vector3f> pts;
  const Eigen::Vector3f n_true = Eigen::Vector3f(0.3f, -0.2f, 1.0f).normalized();
  const Eigen::Vector3f u = n_true.unitOrthogonal(), v = n_true.cross(u);
  addRectangle(pts, Eigen::Vector3f(-0.5f, -0.5f, 0.0f), u, v, 1.0f, 1.0f, 700, 0.01f, rng);
  std::uniform_real_distribution<float> cube(-0.6f, 0.6f);
  for (int i = 0; i < 300; ++i) pts.emplace_back(cube(rng), cube(rng), cube(rng));
  const PointMatrix cloud = toMatrix(pts);
  PlanePatch plane;
  std::vector<std::uint32_t> inliers;
  ASSERT_TRUE(fitPlaneMlesac(cloud, allRows(cloud), 0.01, 1.2 * std::sqrt(3.0), PlaneOptions{}, 1, &plane, &inliers));
  EXPECT_LT(angleDeg(plane.normal, n_true), 1.0);
  std::size_t true_inliers = 0;
  for (const auto r : inliers) true_inliers += r < 700;
  EXPECT_GT(true_inliers, 0.95 * 700);
  // Outliers that happen to lie within 3σ of the plane are inliers by definition: ~5% of them.
  EXPECT_LT(inliers.size() - true_inliers, 0.1 * 300);
}

TEST(Planes, MlesacRejectsCollinearPoints) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 50; ++i) pts.emplace_back(0.02f * static_cast<float>(i), 0.0f, 0.0f);
  const PointMatrix cloud = toMatrix(pts);
  PlanePatch plane;
  std::vector<std::uint32_t> inliers;
  EXPECT_FALSE(fitPlaneMlesac(cloud, allRows(cloud), 0.01, 1.0, PlaneOptions{}, 1, &plane, &inliers));
}

TEST(Planes, GroundPlaneFittedToTiltedRoad) {
  std::mt19937 rng(13);
  std::vector<Eigen::Vector3f> pts;
  // A road 1.6 m below the sensor, sloping 3° uphill ahead, and a building front.
  const float slope = static_cast<float>(3.0 * kPi / 180.0);
  const Eigen::Vector3f ahead(std::cos(slope), 0, std::sin(slope));
  addRectangle(pts, Eigen::Vector3f(0, -6, -1.6f), ahead, Eigen::Vector3f::UnitY(), 15, 12, 12000, 0.01f, rng);
  addRectangle(pts, Eigen::Vector3f(3, 6, -1.5f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitZ(), 10, 6, 4000,
               0.01f, rng);
  const PlaneSegmentation seg = segmentPlanes(toMatrix(pts), PlaneOptions{});
  ASSERT_TRUE(seg.ground.fitted);
  const Eigen::Vector3f n_true = ahead.cross(Eigen::Vector3f::UnitY()).normalized();
  EXPECT_LT(angleDeg(seg.ground.normal, n_true), 1.0);
  EXPECT_GT(seg.ground.normal.z(), 0.0f);  // points up
  const Eigen::Vector3f on_road = Eigen::Vector3f(0, -6, -1.6f) + 5.0f * ahead;
  EXPECT_NEAR(seg.ground.height(on_road + n_true), 1.0f, 0.03f);
}

TEST(Planes, GroundFallsBackToNominalSensorHeight) {
  std::mt19937 rng(17);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(3, 6, -1.5f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitZ(), 10, 6, 4000,
               0.01f, rng);
  PlaneOptions options;
  options.nominal_sensor_height_m = 2.1;
  const PlaneSegmentation seg = segmentPlanes(toMatrix(pts), options);
  EXPECT_FALSE(seg.ground.fitted);
  EXPECT_FLOAT_EQ(seg.ground.height(Eigen::Vector3f(4, 1, -2.1f)), 0.0f);
}

TEST(Planes, GeometricFeaturesOfFloorWallAndClutter) {
  std::mt19937 rng(19);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(0, -5, -1.73f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 10, 10, 10000,
               0.01f, rng);
  const std::size_t floor_end = pts.size();
  addRectangle(pts, Eigen::Vector3f(10, -5, -1.73f), Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitZ(), 10, 4, 4000,
               0.01f, rng);
  const std::size_t wall_end = pts.size();
  // A bush: an isotropic blob standing on the floor, 0.8-1.6 m high.
  std::normal_distribution<float> blob(0, 0.35f);
  for (int i = 0; i < 600; ++i) pts.emplace_back(5 + blob(rng), 2 + blob(rng), -0.5f + blob(rng));
  FeatureMatrix full;
  const PlaneOptions options;
  const PlaneSegmentation seg = computeGeometricFeatures(toMatrix(pts), options, full);
  ASSERT_EQ(full.rows(), static_cast<Eigen::Index>(pts.size()));
  ASSERT_EQ(full.cols(), feature_col::kFullDims);
  using namespace feature_col;
  const auto meanOf = [&](int col, std::size_t begin, std::size_t end) {
    return full.col(col).segment(static_cast<Eigen::Index>(begin), static_cast<Eigen::Index>(end - begin)).mean();
  };
  EXPECT_GT(meanOf(kNormalCos, 0, floor_end), 0.99f);
  EXPECT_LT(meanOf(kNormalCos, floor_end, wall_end), 0.05f);
  EXPECT_LT(meanOf(kPlaneFit, 0, floor_end), 0.01f);
  EXPECT_GT(meanOf(kPlaneFit, wall_end, pts.size()), 0.1f);  // the bush is not planar
  EXPECT_NEAR(meanOf(kHeight, 0, floor_end), 0.0f, 0.02f);
  EXPECT_GT(meanOf(kHeight, wall_end, pts.size()), 0.8f);
  // The floor is a 10 × 10 m patch: its size feature is large, and capped.
  EXPECT_GT(meanOf(kPatchSize, 0, floor_end), 5.0f);
  EXPECT_LE(full.col(kPatchSize).maxCoeff(), static_cast<float>(options.patch_size_cap_m2));
  EXPECT_LE(full.col(kHeight).maxCoeff(), static_cast<float>(options.height_max_m));
  // Appearance columns stay for the image to fill; the remission is the scan's intensity.
  EXPECT_TRUE(full.middleCols(kImageX, kRemission - kImageX).isZero());
  EXPECT_TRUE((full.col(kRemission).array() == 0.5f).all());
  EXPECT_TRUE(seg.ground.fitted);
}

TEST(Planes, SparseScanRingOnTheRoadReadsAsLevel) {
  // A single ring far away: too sparse for any plane. The fallback treats the line as lying in
  // the most level plane containing it.
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 40; ++i) {
    const float a = static_cast<float>(i) * 0.01f;
    pts.emplace_back(30 * std::cos(a), 30 * std::sin(a), -1.73f);
  }
  // ... and a pole: a vertical line reads as vertical.
  for (int i = 0; i < 40; ++i) pts.emplace_back(8.0f, 3.0f, -1.7f + 0.05f * static_cast<float>(i));
  FeatureMatrix full;
  const PlaneSegmentation seg = computeGeometricFeatures(toMatrix(pts), PlaneOptions{}, full);
  EXPECT_TRUE(seg.patches.empty());
  EXPECT_GT(full.col(feature_col::kNormalCos).head(40).minCoeff(), 0.99f);
  EXPECT_LT(full.col(feature_col::kNormalCos).tail(40).maxCoeff(), 0.05f);
  EXPECT_FLOAT_EQ(full.col(feature_col::kPlaneFit).maxCoeff(), 1.0f);
}

TEST(Planes, PointInNoPatchTakesItsNormalFromTheFineNeighbourhood) {
  // A scrap of level ground too small to be kept as a patch (a strip between kerb and wall),
  // with a large wall in the neighbouring 1 m cell. The coarse 3 m neighbourhood is dominated
  // by the wall and reads vertical; the 1.5 m fine neighbourhood holds only the scrap.
  std::mt19937 rng(31);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(0.1f, 0.1f, -1.73f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 0.3f,
               0.3f, 18, 0.005f, rng);
  const std::size_t scrap_end = pts.size();
  addRectangle(pts, Eigen::Vector3f(1.7f, -0.9f, -1.9f), Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitZ(), 2.8f,
               1.8f, 3000, 0.01f, rng);
  const PointMatrix cloud = toMatrix(pts);

  FeatureMatrix full;
  const PlaneOptions options;
  const PlaneSegmentation seg = computeGeometricFeatures(cloud, options, full);
  for (std::size_t k = 0; k < scrap_end; ++k) {
    ASSERT_EQ(seg.patch_of_point[k], -1) << "the scrap must be in no kept patch for this test";
    EXPECT_TRUE(std::isfinite(seg.fine_normal_cos[k]));
  }
  EXPECT_GT(full.col(feature_col::kNormalCos).head(static_cast<Eigen::Index>(scrap_end)).minCoeff(), 0.99f);
  // Points in a kept patch keep the patch's normal: no fine normal is computed for them.
  std::size_t in_patch = 0;
  for (std::size_t k = scrap_end; k < pts.size(); ++k)
    if (seg.patch_of_point[k] >= 0) {
      ++in_patch;
      EXPECT_TRUE(std::isnan(seg.fine_normal_cos[k]));
    }
  EXPECT_GT(in_patch, pts.size() / 2);

  // Without the fine neighbourhood (it never has enough points), the wall decides the normal.
  PlaneOptions coarse_only = options;
  coarse_only.fine_normal_min_points = 1000000;
  FeatureMatrix coarse;
  computeGeometricFeatures(cloud, coarse_only, coarse);
  EXPECT_LT(coarse.col(feature_col::kNormalCos).head(static_cast<Eigen::Index>(scrap_end)).maxCoeff(), 0.5f);
}

TEST(Planes, NonFinitePointsAreIgnored) {
  std::mt19937 rng(23);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(0, 0, -1.7f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 4, 4, 2000,
               0.01f, rng);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  pts.emplace_back(nan, 0, 0);
  pts.emplace_back(inf, 1, 1);
  pts.emplace_back(1e30f, 0, 0);
  FeatureMatrix full;
  const PlaneSegmentation seg = computeGeometricFeatures(toMatrix(pts), PlaneOptions{}, full);
  ASSERT_EQ(seg.patch_of_point.size(), pts.size());
  for (std::size_t k = pts.size() - 3; k < pts.size(); ++k) EXPECT_EQ(seg.patch_of_point[k], -1);
  EXPECT_TRUE(full.allFinite());
  EXPECT_EQ(seg.patches.size(), 1u);
}

TEST(Planes, EmptyCloudGivesNoPatchesAndNominalGround) {
  FeatureMatrix full;
  const PlaneSegmentation seg = computeGeometricFeatures(PointMatrix(0, 4), PlaneOptions{}, full);
  EXPECT_TRUE(seg.patches.empty());
  EXPECT_FALSE(seg.ground.fitted);
  EXPECT_EQ(full.rows(), 0);
}

TEST(Planes, DeterministicForTheSameSeed) {
  std::mt19937 rng(29);
  std::vector<Eigen::Vector3f> pts;
  addRectangle(pts, Eigen::Vector3f(0, 0, -1.7f), Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), 6, 6, 3000,
               0.03f, rng);
  std::uniform_real_distribution<float> cube(0, 6);
  for (int i = 0; i < 1000; ++i) pts.emplace_back(cube(rng), cube(rng), cube(rng) - 1.7f);
  const PointMatrix cloud = toMatrix(pts);
  const PlaneSegmentation a = segmentPlanes(cloud, PlaneOptions{}), b = segmentPlanes(cloud, PlaneOptions{});
  EXPECT_EQ(a.patch_of_point, b.patch_of_point);
  ASSERT_EQ(a.patches.size(), b.patches.size());
  for (std::size_t k = 0; k < a.patches.size(); ++k) EXPECT_EQ(a.patches[k].normal, b.patches[k].normal);
}

TEST(Planes, OptionsValidationNamesTheField) {
  PlaneOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.cell_size_m = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("cell_size_m"), std::string::npos);
  o = PlaneOptions{};
  o.merge_max_angle_deg = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("merge_max_angle_deg"), std::string::npos);
  o = PlaneOptions{};
  o.height_min_m = 6;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("height_min_m"), std::string::npos);
  o = PlaneOptions{};
  o.fine_normal_cell_m = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("fine_normal_cell_m"), std::string::npos);
  o = PlaneOptions{};
  o.fine_normal_min_spread_m = -0.1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("fine_normal_min_spread_m"), std::string::npos);
}

}  // namespace
}  // namespace semmap

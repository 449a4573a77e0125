#include "tests/api/map_fixture.hpp"

#include "tests/common/test_data.hpp"

namespace semmap::test {

GeoPoint testOrigin() { return GeoPoint{51.75197, -1.25775, 110.0}; }

LabelledScan rectangleScan(const Eigen::Vector3d& corner, const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v,
                           double step_m, ClassId cls, float confidence, std::int64_t stamp_ns) {
  const int nu = static_cast<int>(edge_u.norm() / step_m) + 1;
  const int nv = static_cast<int>(edge_v.norm() / step_m) + 1;
  const auto leaves = static_cast<Eigen::Index>(ClassSet::defaultSet().numLeaves());
  LabelledScan scan;
  scan.stamp_ns = stamp_ns;
  scan.frame_id = "fixture-" + std::to_string(stamp_ns);
  scan.points_lidar.resize(nu * nv, 4);
  scan.posterior.resize(nu * nv, leaves);
  const float rest = (1.0f - confidence) / static_cast<float>(leaves - 1);
  Eigen::Index row = 0;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j, ++row) {
      const Eigen::Vector3d p = corner + edge_u * (static_cast<double>(i) / std::max(1, nu - 1)) +
                                edge_v * (static_cast<double>(j) / std::max(1, nv - 1));
      scan.points_lidar.row(row) << static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 0.5f;
      scan.posterior.row(row).setConstant(rest);
      scan.posterior(row, cls.value) = confidence;
      scan.class_id.push_back(cls);
      scan.source_index.push_back(static_cast<std::uint32_t>(row));
      scan.segment_id.push_back(-1);
    }
  }
  return scan;
}

TestMap makeTestMap(const std::string& tag) {
  TestMap t;
  t.dir = tempDir(tag);
  t.path = t.dir + "/map.db";
  MapOptions options;
  options.origin = testOrigin();
  options.resolution_m = 0.1;
  t.map = SemanticMap::open(t.path, options);
  const ClassSet& cs = t.map->classes();
  Pose pose;
  pose.source = "fixture";
  pose.enu_origin = testOrigin();
  const std::int64_t run = t.map->beginRun("fixture", "hand-made");
  t.map->integrate(run, rectangleScan({2, 1, 0}, {8, 0, 0}, {0, 2, 0}, 0.05, *cs.find("pavement"), 0.9f, 1), pose);
  t.map->integrate(run, rectangleScan({2, -4, 0}, {8, 0, 0}, {0, 3, 0}, 0.05, *cs.find("tarmac"), 0.8f, 2), pose);
  t.map->integrate(run, rectangleScan({12, -4, 0}, {0, 7, 0}, {0, 0, 3}, 0.05, *cs.find("brick_wall"), 0.7f, 3), pose);
  t.map->flush();
  return t;
}

}  // namespace semmap::test

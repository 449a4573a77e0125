// Fusion pays on real data: SemanticKITTI sequence 00 frames 0-2 (real scans, real poses) with
// labels corrupted like a calibrated segment-voting classifier errs (tests/mapstore/street_scene.hpp).
// Labels read back from the fused map must beat the single-frame labels.
#include <gtest/gtest.h>

#include <iostream>

#include "drivers/source.hpp"
#include "mapstore/semantic_map.hpp"
#include "tests/common/test_data.hpp"
#include "tests/mapstore/street_scene.hpp"

namespace semmap {
namespace {

TEST(KittiFusion, FusedMapBeatsSingleFrameLabels) {
  SEMMAP_SHARED_OR_SKIP(seq, "semantic-kitti/sequences/00");
  const auto source = openSource(seq);
  MapOptions o;
  o.origin = source->info().geo_origin.value_or(GeoPoint{48.98254, 8.39036, 116.38});
  o.resolution_m = 0.1;
  auto map = SemanticMap::open(test::tempDir("kitti-fusion") + "/map.db", o);
  const auto run = map->beginRun(seq, "noisy-truth");
  struct Labelled {
    LabelledScan scan;
    Pose pose;
    std::vector<ClassId> truth;
  };
  std::vector<Labelled> frames;
  for (std::size_t i = 0; i < source->size(); ++i) {
    Frame f = source->frame(i);
    if (f.point_labels.empty() || !f.pose) continue;
    Labelled l;
    l.pose = *f.pose;
    l.scan = test::noisyScan(f.points_lidar, f.point_labels, f.pose->T_world_lidar, i, 5, 0.3, map->classes(), &l.truth);
    l.scan.stamp_ns = f.stamp_ns + 1;
    ASSERT_TRUE(map->integrate(run, l.scan, l.pose));
    frames.push_back(std::move(l));
  }
  ASSERT_GE(frames.size(), 3u);
  std::vector<ClassId> truth, single, fused;
  for (const auto& l : frames)
    for (std::size_t k = 0; k < l.scan.size(); ++k) {
      const Eigen::Vector3d w = l.pose.T_world_lidar * l.scan.points_lidar.row(Eigen::Index(k)).head<3>().transpose().cast<double>();
      truth.push_back(l.truth[k]);
      single.push_back(l.scan.class_id[k]);
      const auto hit = map->voxelAt(w);
      fused.push_back(hit ? hit->cls : kIgnored);
    }
  const auto s = test::computeIou(truth, single, map->classes().numLeaves());
  const auto f = test::computeIou(truth, fused, map->classes().numLeaves());
  std::cout << "[kitti-fusion] single-frame mIoU " << s.mean << ", fused mIoU " << f.mean << "\n";
  EXPECT_GT(f.mean, s.mean + 0.04);
}

}  // namespace
}  // namespace semmap

#pragma once
// A small real map for API tests: a SemanticMap (real SQLite, real OctoMap tiles) in a temp
// folder, filled with hand-made labelled scans whose geometry and classes are known:
//   pavement  plane z = 0,   x ∈ [2, 10], y ∈ [1, 3]
//   tarmac    plane z = 0,   x ∈ [2, 10], y ∈ [-4, -1]
//   brick_wall plane x = 12, y ∈ [-4, 3], z ∈ [0, 3]
// all seen from a lidar at the ENU origin (identity pose), 0.1 m voxels.
#include <memory>
#include <string>

#include "mapstore/semantic_map.hpp"

namespace semmap::test {

struct TestMap {
  std::string dir;
  std::string path;
  std::unique_ptr<SemanticMap> map;
};

/// Carfax, Oxford: the origin of the test map.
GeoPoint testOrigin();

/// Builds the map above in a fresh temp folder (one frame per class, committed).
TestMap makeTestMap(const std::string& tag);

/// A labelled scan of the points of an axis-aligned rectangle sampled every `step_m`,
/// all labelled `cls` with posterior `confidence` (the rest spread evenly).
LabelledScan rectangleScan(const Eigen::Vector3d& corner, const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v,
                           double step_m, ClassId cls, float confidence, std::int64_t stamp_ns);

}  // namespace semmap::test

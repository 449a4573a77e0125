#include "mapstore/export.hpp"

#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "mapstore/semantic_octree.hpp"
#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"
#include "tests/mapstore/street_scene.hpp"

namespace semmap {
namespace {

class ExportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(test::tempDir("mapstore-export"));
    test::StreetParams p;
    p.length_m = 8;
    p.step_m = 2;
    p.azimuth_step_deg = 1.0;
    p.beams = 24;
    p.patch_error_rate = 0.0;
    test::StreetScene scene(p);
    MapOptions o;
    o.origin = p.origin;
    o.resolution_m = 0.2;
    o.tile_size_m = 16;
    map_ = SemanticMap::open(*dir_ + "/map.db", o).release();
    const auto run = map_->beginRun("street", "truth");
    for (std::size_t i = 0; i < scene.frames(); ++i) {
      const auto f = scene.frame(i);
      map_->integrate(run, f.scan, f.pose);
    }
    voxels_ = static_cast<std::size_t>(map_->info().voxels);
  }
  static void TearDownTestSuite() {
    delete map_;
    delete dir_;
  }
  static std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  /// The header lines of a PLY / PCD file up to and including `last`, and the byte offset after it.
  static std::vector<std::string> header(const std::string& bytes, const std::string& last, std::size_t* body) {
    std::vector<std::string> lines;
    std::size_t pos = 0;
    while (pos < bytes.size()) {
      const auto nl = bytes.find('\n', pos);
      lines.push_back(bytes.substr(pos, nl - pos));
      pos = nl + 1;
      if (lines.back().rfind(last, 0) == 0) break;
    }
    *body = pos;
    return lines;
  }
  static std::string* dir_;
  static SemanticMap* map_;
  static std::size_t voxels_;
};
std::string* ExportTest::dir_ = nullptr;
SemanticMap* ExportTest::map_ = nullptr;
std::size_t ExportTest::voxels_ = 0;

TEST_F(ExportTest, BinaryPlyHasAConsistentHeaderAndBody) {
  const auto r = exportMap(*map_, ExportFormat::kPly, *dir_ + "/m.ply");
  EXPECT_EQ(r.voxels, voxels_);
  const std::string bytes = slurp(*dir_ + "/m.ply");
  std::size_t body = 0;
  const auto lines = header(bytes, "end_header", &body);
  EXPECT_EQ(lines[0], "ply");
  EXPECT_EQ(lines[1], "format binary_little_endian 1.0");
  EXPECT_NE(std::find(lines.begin(), lines.end(), "element vertex " + std::to_string(voxels_)), lines.end());
  EXPECT_NE(std::find(lines.begin(), lines.end(), "property uchar class_id"), lines.end());
  const std::size_t stride = 3 * 4 + 3 + 1 + 4 + 2;
  EXPECT_EQ(bytes.size() - body, voxels_ * stride);
  // The first vertex's class id is a known class and its colour is that class's.
  const auto cls = static_cast<std::uint8_t>(bytes[body + 15]);
  ASSERT_TRUE(map_->classes().contains(ClassId(cls)));
  EXPECT_EQ(static_cast<std::uint8_t>(bytes[body + 12]), map_->classes().info(ClassId(cls)).color.r);
}

TEST_F(ExportTest, AsciiPlyAndPcdParseBack) {
  ExportOptions o;
  o.binary = false;
  exportMap(*map_, ExportFormat::kPly, *dir_ + "/a.ply", o);
  std::size_t body = 0;
  const std::string ply = slurp(*dir_ + "/a.ply");
  header(ply, "end_header", &body);
  std::istringstream rows(ply.substr(body));
  std::size_t n = 0;
  for (std::string line; std::getline(rows, line); ++n) {
    std::istringstream f(line);
    double x, y, z, conf;
    int r, g, b, cls, obs;
    ASSERT_TRUE(f >> x >> y >> z >> r >> g >> b >> cls >> conf >> obs) << line;
    EXPECT_GE(conf, 0.0);
    EXPECT_LE(conf, 1.0);
    EXPECT_GE(obs, 1);
  }
  EXPECT_EQ(n, voxels_);

  exportMap(*map_, ExportFormat::kPcd, *dir_ + "/m.pcd");
  const std::string pcd = slurp(*dir_ + "/m.pcd");
  const auto lines = header(pcd, "DATA", &body);
  EXPECT_NE(std::find(lines.begin(), lines.end(), "FIELDS x y z rgb label confidence observations"), lines.end());
  EXPECT_NE(std::find(lines.begin(), lines.end(), "POINTS " + std::to_string(voxels_)), lines.end());
  EXPECT_EQ(lines.back(), "DATA binary");
  EXPECT_EQ(pcd.size() - body, voxels_ * 28);
}

TEST_F(ExportTest, OctreesAreReadableByOctomap) {
  exportMap(*map_, ExportFormat::kSemanticOt, *dir_ + "/m.ot");
  std::unique_ptr<octomap::AbstractOcTree> t(octomap::AbstractOcTree::read(*dir_ + "/m.ot"));
  auto* semantic = dynamic_cast<SemanticOcTree*>(t.get());
  ASSERT_NE(semantic, nullptr);
  std::size_t labelled = 0;
  for (auto it = semantic->begin_leafs(); it != semantic->end_leafs(); ++it)
    if (it->belief().observed() && semantic->isNodeOccupied(*it)) ++labelled;
  EXPECT_EQ(labelled, voxels_);

  exportMap(*map_, ExportFormat::kColorOt, *dir_ + "/c.ot");
  std::unique_ptr<octomap::AbstractOcTree> c(octomap::AbstractOcTree::read(*dir_ + "/c.ot"));
  auto* color = dynamic_cast<octomap::ColorOcTree*>(c.get());
  ASSERT_NE(color, nullptr);
  EXPECT_EQ(color->getNumLeafNodes(), voxels_);
  const auto leaf = color->begin_leafs();
  EXPECT_TRUE(leaf->isColorSet() || leaf->getColor() == octomap::ColorOcTreeNode::Color(255, 255, 255));
}

TEST_F(ExportTest, GeoJsonIsAFeatureCollectionInLonLat) {
  const auto r = exportMap(*map_, ExportFormat::kGeoJson, *dir_ + "/m.geojson");
  const auto j = nlohmann::json::parse(slurp(*dir_ + "/m.geojson"));
  EXPECT_EQ(j.at("type"), "FeatureCollection");
  ASSERT_EQ(j.at("features").size(), r.voxels);
  ASSERT_GE(r.voxels, 3u);
  const GeoPoint origin = map_->info().origin;
  for (const auto& f : j.at("features")) {
    EXPECT_EQ(f.at("type"), "Feature");
    EXPECT_TRUE(map_->classes().find(f.at("properties").at("class").get<std::string>()));
    EXPECT_EQ(f.at("geometry").at("type"), "MultiPolygon");
    for (const auto& polygon : f.at("geometry").at("coordinates"))
      for (const auto& ring : polygon) {
        ASSERT_GE(ring.size(), 4u);
        EXPECT_EQ(ring.front(), ring.back());
        // [lon, lat] within a few hundred metres of the origin.
        EXPECT_NEAR(ring[0][0].get<double>(), origin.lon_deg, 0.01);
        EXPECT_NEAR(ring[0][1].get<double>(), origin.lat_deg, 0.01);
      }
  }
}

TEST_F(ExportTest, CostmapIsARosMapServerMap) {
  ExportOptions o;
  o.costmap.resolution_m = 0.5;
  o.costmap.class_costs = {{*map_->classes().find("tarmac"), 0}, {*map_->classes().find("wall"), 254}};
  const auto r = exportMap(*map_, ExportFormat::kCostmap, *dir_ + "/cost.pgm", o);
  ASSERT_EQ(r.files.size(), 2u);
  const std::string pgm = slurp(*dir_ + "/cost.pgm");
  std::istringstream in(pgm);
  std::string magic, comment;
  int w = 0, h = 0, maxval = 0;
  in >> magic;
  in.ignore(1);
  std::getline(in, comment);
  in >> w >> h >> maxval;
  in.ignore(1);
  EXPECT_EQ(magic, "P5");
  EXPECT_EQ(maxval, 255);
  EXPECT_EQ(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), r.voxels);
  EXPECT_EQ(pgm.size() - static_cast<std::size_t>(in.tellg()), r.voxels);
  EXPECT_NE(pgm.find(static_cast<char>(205)), std::string::npos);  // unknown cells
  EXPECT_NE(pgm.find(static_cast<char>(255)), std::string::npos);  // free road
  const std::string yaml = slurp(*dir_ + "/cost.yaml");
  for (const char* key : {"image: cost.pgm", "resolution: 0.5", "origin: [", "negate: 0", "occupied_thresh: 0.65",
                          "free_thresh: 0.196", "mode: trinary"})
    EXPECT_NE(yaml.find(key), std::string::npos) << key;
}

TEST_F(ExportTest, BboxLimitsTheExportAndBadPathsFail) {
  ExportOptions o;
  o.bbox_enu = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(4, 4, 3));
  const auto r = exportMap(*map_, ExportFormat::kPly, *dir_ + "/box.ply", o);
  EXPECT_GT(r.voxels, 0u);
  EXPECT_LT(r.voxels, voxels_);
  EXPECT_THROW(exportMap(*map_, ExportFormat::kPly, "/nonexistent-dir/x.ply"), Error);
  EXPECT_THROW(parseExportFormat("las", "--format"), Error);
  EXPECT_EQ(parseExportFormat("color-ot", "--format"), ExportFormat::kColorOt);
}

}  // namespace
}  // namespace semmap

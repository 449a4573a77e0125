#include "api/endpoints.hpp"

#include <gtest/gtest.h>

#include <mutex>
#include <nlohmann/json.hpp>

#include "api/base64.hpp"
#include "api/json_codec.hpp"
#include "mapstore/fusion.hpp"
#include "pipeline/error.hpp"
#include "tests/api/map_fixture.hpp"

namespace semmap::api {
namespace {

using nlohmann::json;

/// A FrameSink that keeps what it is given and can be told to be full.
class RecordingSink : public FrameSink {
 public:
  SubmitResult submit(Frame frame, const std::string& origin) override {
    std::lock_guard lock(mutex);
    if (full) return {false, "", "2 frames waiting", true};
    frames.push_back(std::move(frame));
    std::string id = "h";
    id += std::to_string(frames.size());
    FrameStatus s;
    s.id = id;
    s.origin = origin;
    s.stamp_ns = frames.back().stamp_ns;
    statuses[id] = s;
    return {true, id, "", false};
  }
  std::optional<FrameStatus> status(const std::string& id) const override {
    std::lock_guard lock(mutex);
    auto it = statuses.find(id);
    if (it == statuses.end()) return std::nullopt;
    return it->second;
  }
  mutable std::mutex mutex;
  bool full = false;
  std::vector<Frame> frames;
  std::map<std::string, FrameStatus> statuses;
};

class EndpointsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { fixture_ = new test::TestMap(test::makeTestMap("endpoints")); }
  static void TearDownTestSuite() {
    delete fixture_;
    fixture_ = nullptr;
  }
  const SemanticMap& map() const { return *fixture_->map; }
  static test::TestMap* fixture_;
  RecordingSink sink_;
  Endpoints endpoints_{*fixture_->map, &sink_};
};
test::TestMap* EndpointsTest::fixture_ = nullptr;

json body(const Reply& r) { return json::parse(r.body); }

/// Runs f expecting semmap::Error naming `field`.
template <class F>
void expectInvalid(F f, const std::string& field) {
  try {
    f();
    ADD_FAILURE() << "accepted; expected an error on " << field;
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), field) << e.what();
  }
}

TEST_F(EndpointsTest, NearestFindsTheClosestVoxelOfTheClass) {
  const Reply r = endpoints_.nearest({{"class", "pavement"}, {"x", "0"}, {"y", "0"}});
  ASSERT_EQ(r.status, 200);
  const json j = body(r);
  ASSERT_EQ(j["results"].size(), 1u);
  const json& hit = j["results"][0];
  EXPECT_EQ(hit["class"], "pavement");
  // The pavement patch starts at (2, 1, 0): its nearest voxel centre is within a voxel of it.
  EXPECT_NEAR(hit["distance_m"].get<double>(), std::sqrt(5.0), 0.15);
  EXPECT_NEAR(hit["enu"][0].get<double>(), 2.0, 0.1);
  EXPECT_NEAR(hit["wgs84"][0].get<double>(), test::testOrigin().lat_deg, 1e-4);
  // One frame saw the patch (tests/api/map_fixture.cpp): every vote agrees, weighted by the
  // evidence of one observation.
  ASSERT_EQ(hit["observations"].get<int>(), 1);
  EXPECT_NEAR(hit["confidence"].get<double>(), 1.0 / (1.0 + kConfidencePseudoObservations), 1e-6);
}

TEST_F(EndpointsTest, NearestHonoursKDistanceInnerNodesAndWgs84) {
  const json k3 = body(endpoints_.nearest({{"class", "wall"}, {"x", "0"}, {"y", "0"}, {"k", "3"}, {"min_patch_m2", "0"}}));
  ASSERT_EQ(k3["results"].size(), 3u);
  EXPECT_EQ(k3["results"][0]["class"], "brick_wall");
  EXPECT_LE(k3["results"][0]["distance_m"].get<double>(), k3["results"][2]["distance_m"].get<double>());
  const json none = body(endpoints_.nearest({{"class", "pavement"}, {"x", "0"}, {"y", "0"}, {"max_distance_m", "1"}}));
  EXPECT_TRUE(none["results"].empty());
  const json vehicle = body(endpoints_.nearest({{"class", "vehicle"}, {"x", "0"}, {"y", "0"}}));
  EXPECT_TRUE(vehicle["results"].empty());
  const GeoPoint at = map().toWgs84(Eigen::Vector3d(5, 2, 0));
  const json geo = body(endpoints_.nearest({{"class", "pavement"},
                                            {"lat", std::to_string(at.lat_deg)},
                                            {"lon", std::to_string(at.lon_deg)},
                                            {"alt", std::to_string(at.alt_m)}}));
  EXPECT_LT(geo["results"][0]["distance_m"].get<double>(), 0.2);
}

TEST_F(EndpointsTest, NearestSpellsEachHitAsHitJsonDoes) {
  // The reply is written without nlohmann (JsonWriter); its hits must read back exactly as the
  // shared nlohmann form (used by /v1/voxels) of the same hits.
  const json k3 =
      body(endpoints_.nearest({{"class", "wall"}, {"x", "0.3"}, {"y", "-0.7"}, {"k", "3"}, {"min_patch_m2", "0.5"}}));
  NearestQuery q;
  q.cls = *map().classes().find("wall");
  q.at_enu = Eigen::Vector3d(0.3, -0.7, 0.0);
  q.k = 3;
  q.min_patch_m2 = 0.5;
  const auto hits = map().nearest(q);
  ASSERT_FALSE(hits.empty());
  ASSERT_EQ(k3["results"].size(), hits.size());
  for (std::size_t i = 0; i < hits.size(); ++i) EXPECT_EQ(k3["results"][i], hitJson(hits[i], map().classes())) << i;
  EXPECT_EQ(k3["query"], (json{{"class", "wall"}, {"enu", {0.3, -0.7, 0.0}}, {"k", 3}, {"max_distance_m", 50.0},
                               {"min_confidence", 0.0}, {"min_patch_m2", 0.5}}));
}

TEST_F(EndpointsTest, NearestRefusesBadParameters) {
  expectInvalid([&] { endpoints_.nearest({{"x", "0"}, {"y", "0"}}); }, "class");
  expectInvalid([&] { endpoints_.nearest({{"class", "lava"}, {"x", "0"}, {"y", "0"}}); }, "class");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "nan"}, {"y", "0"}}); }, "x");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"k", "0"}}); }, "k");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"k", "1001"}}); }, "k");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"min_confidence", "1.5"}}); },
                "min_confidence");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"min_patch_m2", "-1"}}); }, "min_patch_m2");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"min_patch_m2", "101"}}); }, "min_patch_m2");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"lat", "51"}}); }, "lat");
  expectInvalid([&] { endpoints_.nearest({{"class", "tarmac"}, {"x", "0"}, {"y", "0"}, {"radius", "3"}}); }, "radius");
}

TEST_F(EndpointsTest, VoxelsPagesThroughABox) {
  const Params base{{"bbox", "1,0,11,4"}, {"class", "pavement"}, {"limit", "100"}};
  const json first = body(endpoints_.voxels(base));
  ASSERT_EQ(first["count"], 100);
  ASSERT_TRUE(first["next_offset"].is_number());
  EXPECT_EQ(first["next_offset"], 100);
  Params last = base;
  last.erase("limit");
  last.emplace("limit", "10000");
  const json all = body(endpoints_.voxels(last));
  EXPECT_TRUE(all["next_offset"].is_null());
  EXPECT_GT(all["count"].get<int>(), 100);
  for (const json& v : all["voxels"]) EXPECT_EQ(v["class"], "pavement");
  expectInvalid([&] { endpoints_.voxels({{"bbox", "0,0,5000,5"}}); }, "bbox");
  expectInvalid([&] { endpoints_.voxels({{"bbox", "0,0,1,1"}, {"limit", "100000"}}); }, "limit");
}

TEST_F(EndpointsTest, DescribeNamesTheClassesAround) {
  const json j = body(endpoints_.describe({{"x", "6"}, {"y", "0"}, {"radius_m", "3.5"}}));
  const std::string text = j["description"];
  EXPECT_NE(text.find("Pavement"), std::string::npos) << text;
  EXPECT_NE(text.find("Tarmac"), std::string::npos) << text;
  EXPECT_GT(j["voxels"].get<int>(), 0);
  expectInvalid([&] { endpoints_.describe({{"x", "6"}, {"y", "0"}, {"radius_m", "-1"}}); }, "radius_m");
}

TEST_F(EndpointsTest, CostmapRastersTheCostsInEveryFormat) {
  const Params p{{"bbox", "0,-5,14,5"}, {"resolution_m", "0.5"}, {"costs", "pavement:0,tarmac:254,wall:200"}};
  const Reply r = endpoints_.costmap(p);
  const json j = body(r);
  ASSERT_EQ(j["width"], 28);
  ASSERT_EQ(j["height"], 20);
  const auto cell = [&](double x, double y) {
    const int col = static_cast<int>((x - 0) / 0.5), row = static_cast<int>((y + 5) / 0.5);
    return j["cells"][static_cast<std::size_t>(row * 28 + col)].get<int>();
  };
  EXPECT_EQ(cell(5.2, 2.2), 0);    // pavement
  EXPECT_EQ(cell(5.2, -2.2), 254); // tarmac
  EXPECT_EQ(cell(12.1, 0.2), 200); // brick wall, costed through its parent
  EXPECT_EQ(cell(0.2, 4.7), 255);  // never observed
  Params q = p;
  q.emplace("format", "pgm");
  const Reply pgm = endpoints_.costmap(q);
  ASSERT_EQ(pgm.content_type, "image/x-portable-graymap");
  ASSERT_EQ(pgm.body.rfind("P5\n", 0), 0u);
  EXPECT_NE(pgm.body.find("\n28 20\n255\n"), std::string::npos);
  EXPECT_EQ(pgm.body.size() - pgm.body.rfind("\n255\n") - 5, 28u * 20u);
  q.find("format")->second = "yaml";
  const Reply yaml = endpoints_.costmap(q);
  EXPECT_NE(yaml.body.find("image: costmap.pgm"), std::string::npos) << yaml.body;
  EXPECT_NE(yaml.body.find("resolution: 0.5"), std::string::npos) << yaml.body;
  q.find("format")->second = "png";
  const Reply png = endpoints_.costmap(q);
  EXPECT_EQ(png.content_type, "image/png");
  EXPECT_EQ(png.body.substr(1, 3), "PNG");
  expectInvalid([&] { endpoints_.costmap({{"bbox", "0,0,10,10"}}); }, "costs");
  expectInvalid([&] { endpoints_.costmap({{"bbox", "0,0,10,10"}, {"costs", "tarmac:300"}}); }, "costs");
  expectInvalid([&] { endpoints_.costmap({{"bbox", "0,0,10,10"}, {"costs", "tarmac:1,tarmac:2"}}); }, "costs");
  expectInvalid([&] { endpoints_.costmap({{"bbox", "0,0,2000,2000"}, {"costs", "tarmac:1"}, {"resolution_m", "0.05"}}); },
                "resolution_m");
}

TEST_F(EndpointsTest, ExportReturnsTheStoreFiles) {
  const Reply ply = endpoints_.exportMap({{"format", "ply"}, {"bbox", "0,0,11,4"}, {"ascii", "1"}});
  ASSERT_EQ(ply.status, 200);
  ASSERT_EQ(ply.body.rfind("ply\n", 0), 0u);
  EXPECT_NE(ply.body.find("format ascii"), std::string::npos);
  const Reply geo = endpoints_.exportMap({{"format", "geojson"}});
  EXPECT_EQ(geo.content_type, "application/geo+json");
  const json fc = json::parse(geo.body);
  EXPECT_EQ(fc["type"], "FeatureCollection");
  EXPECT_FALSE(fc["features"].empty());
  expectInvalid([&] { endpoints_.exportMap({{"format", "obj"}}); }, "format");
  expectInvalid([&] { endpoints_.exportMap({}); }, "format");
  Endpoints tiny(map(), nullptr, [] {
    QueryLimits l;
    l.max_export_bytes = 100;
    return l;
  }());
  expectInvalid([&] { tiny.exportMap({{"format", "ply"}}); }, "bbox");
}

TEST(ParseClassCosts, LeafBeatsItsParentWhateverTheOrder) {
  const ClassSet& cs = ClassSet::defaultSet();
  const auto costs = parseClassCosts("brick_wall:10,wall:254", cs);
  std::map<std::string, int> by_name;
  for (const auto& [id, c] : costs) by_name[cs.info(id).name] = c;
  EXPECT_EQ(by_name["brick_wall"], 10);
  EXPECT_EQ(by_name["stone_wall"], 254);
  EXPECT_EQ(by_name.count("tarmac"), 0u);
}

TEST_F(EndpointsTest, MapAndClassesDescribeTheMap) {
  const json m = body(endpoints_.mapInfo({}));
  EXPECT_EQ(m["frames"], 3);
  EXPECT_GT(m["counts"]["pavement"].get<int>(), 0);
  EXPECT_LT(m["bounds"]["min_enu"][0].get<double>(), 2.1);
  EXPECT_GT(m["bounds_wgs84"]["max"][0].get<double>(), m["bounds_wgs84"]["min"][0].get<double>());
  const json c = body(endpoints_.classes({}));
  EXPECT_EQ(c["classes"].size(), ClassSet::defaultSet().size());
  expectInvalid([&] { endpoints_.mapInfo({{"verbose", "1"}}); }, "verbose");
}

std::string minimalFrameJson() {
  std::string scan(16, '\0');
  const float p[4] = {5, 0, 0, 0.5f};
  std::memcpy(scan.data(), p, 16);
  return json{{"stamp_ns", 77},
              {"pose", {{"T_world_lidar", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}}},
              {"scan", {{"data", base64Encode(scan)}}}}
      .dump();
}

TEST_F(EndpointsTest, PostFrameQueuesAndReportsStatus) {
  const Reply r = endpoints_.postFrame("application/json; charset=utf-8", minimalFrameJson(), std::nullopt);
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string id = body(r)["id"];
  ASSERT_EQ(sink_.frames.size(), 1u);
  EXPECT_EQ(sink_.frames[0].stamp_ns, 77);
  const json s = body(endpoints_.frameStatus(id));
  EXPECT_EQ(s["status"], "queued");
  EXPECT_EQ(endpoints_.frameStatus("h999").status, 404);
}

TEST_F(EndpointsTest, PostFrameAppliesBackPressureAndChecksTheMediaType) {
  sink_.full = true;
  const Reply full = endpoints_.postFrame("application/json", minimalFrameJson(), std::nullopt);
  EXPECT_EQ(full.status, 503);
  ASSERT_EQ(full.headers.size(), 1u);
  EXPECT_EQ(full.headers[0].first, "Retry-After");
  EXPECT_EQ(endpoints_.postFrame("text/plain", "hello", std::nullopt).status, 415);
  Endpoints read_only(map(), nullptr);
  EXPECT_EQ(read_only.postFrame("application/json", minimalFrameJson(), std::nullopt).status, 503);
}

TEST_F(EndpointsTest, HealthIsCheap) {
  const json h = body(endpoints_.health({}, 4));
  EXPECT_EQ(h["status"], "ok");
  EXPECT_EQ(h["queue_depth"], 4);
  EXPECT_EQ(h["ingest"], "enabled");
  EXPECT_TRUE(h["problems"].empty());
}

TEST_F(EndpointsTest, HealthIsDegradedWhileFramesFailToFuseOrThePipelineFallsBehind) {
  Metrics metrics;
  const auto t0 = Metrics::Clock::now();
  for (int i = 0; i < 5; ++i) metrics.frameDoneAt(t0, true);
  metrics.fusionFailed("disk is full");
  json h = body(endpoints_.health({}, 0, metrics.pipelineHealthAt(t0)));
  EXPECT_EQ(h["status"], "degraded");
  ASSERT_EQ(h["problems"].size(), 1u);
  EXPECT_NE(h["problems"][0].get<std::string>().find("1 of the last 6 frames could not be fused"), std::string::npos)
      << h.dump();
  EXPECT_NE(h["problems"][0].get<std::string>().find("disk is full"), std::string::npos);
  EXPECT_EQ(h["pipeline"]["recent_failures"], 1);
  // The failure leaves the window once kRecentFrames later frames were fused.
  for (std::size_t i = 0; i < Metrics::kRecentFrames; ++i) metrics.frameDoneAt(t0, true);
  EXPECT_EQ(body(endpoints_.health({}, 0, metrics.pipelineHealthAt(t0)))["status"], "ok");

  // 10 frames/s arrive for 12 s, 3 are done: behind.
  Metrics slow;
  for (int i = 0; i < 120; ++i) {
    const auto t = t0 + std::chrono::milliseconds(100 * i);
    slow.frameInAt(t);
    if (i % 3 == 0) slow.frameDoneAt(t, true);
  }
  h = body(endpoints_.health({}, 0, slow.pipelineHealthAt(t0 + std::chrono::seconds(12))));
  EXPECT_EQ(h["status"], "degraded") << h.dump();
  EXPECT_TRUE(h["pipeline"]["behind"].get<bool>());
  EXPECT_NEAR(h["pipeline"]["arriving_per_s"].get<double>(), 10.0, 1.0);
  EXPECT_NEAR(h["pipeline"]["done_per_s"].get<double>(), 3.3, 0.5);
  // A read-only server (no pipeline) says nothing of it.
  Endpoints read_only(map(), nullptr);
  EXPECT_FALSE(body(read_only.health({}, 0, slow.pipelineHealthAt(t0)))["pipeline"].is_object());
}

TEST(MetricsHealth, KeepingUpIsNotBehindAndAShortHistoryIsNeverBehind) {
  Metrics m;
  const auto t0 = Metrics::Clock::now();
  for (int i = 0; i < 150; ++i) {
    const auto t = t0 + std::chrono::milliseconds(100 * i);
    m.frameInAt(t);
    if (i > 0) m.frameDoneAt(t, i % 2 == 0);  // fused or duplicate: both are done
  }
  const PipelineHealth h = m.pipelineHealthAt(t0 + std::chrono::milliseconds(14900));
  EXPECT_FALSE(h.behind);
  EXPECT_NEAR(h.arriving_per_s, 10.0, 0.2);
  Metrics young;
  young.frameInAt(t0);
  EXPECT_FALSE(young.pipelineHealthAt(t0 + std::chrono::seconds(3)).behind);  // window not yet full
}

}  // namespace
}  // namespace semmap::api

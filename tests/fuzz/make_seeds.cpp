// Writes the seed corpora of the fuzz targets, <corpus>/<name>/ (checked in as tests/fuzz/corpus):
// fixtures of tests/data copied (a few truncated), text inputs written out, and binary files
// made with the project's own writers (LogWriter, Model::write, encode, Tile::serialise,
// savePointCloud), so that the seeds follow the formats when they change. Every seed is a few
// KB at most; the fuzzer grows its own corpus from them in build-fuzz/corpus. Each seed is then
// read back with its target's reader: accepted, or refused when its name starts with
// `refused_` (a seed the reader turns away only exercises the first check that fails).
//
// Usage: fuzz_make_seeds <corpus dir>   (scripts/fuzz --make-seeds runs it on tests/fuzz/corpus)
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "api/base64.hpp"
#include "api/frame_codec.hpp"
#include "api/request_head.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/kitti_scan.hpp"
#include "drivers/log_format.hpp"
#include "drivers/oxts.hpp"
#include "drivers/pointcloud_io.hpp"
#include "mapstore/frame_voxels.hpp"
#include "mapstore/tile.hpp"
#include "pipeline/error.hpp"
#include "pipeline/model.hpp"
#include "tests/fuzz/frame_checks.hpp"

namespace {

namespace fs = std::filesystem;
using namespace semmap;

const fs::path kData = fs::path(SEMMAP_SOURCE_DIR) / "tests" / "data";

class Corpus {
 public:
  explicit Corpus(fs::path root) : root_(std::move(root)) {}

  void write(const std::string& target, const std::string& name, std::string_view bytes) {
    const fs::path dir = root_ / target;
    fs::create_directories(dir);
    std::ofstream out(dir / name, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw Error(ErrorKind::kIo, (dir / name).string(), "cannot write seed");
  }
  /// A fixture of tests/data, whole or its first `max_bytes`.
  void copy(const std::string& target, const std::string& name, const fs::path& fixture,
            std::size_t max_bytes = SIZE_MAX) {
    std::string bytes = readFile(kData / fixture);
    write(target, name, std::string_view(bytes).substr(0, max_bytes));
  }
  /// A file made by a writer that takes a path: written to a scratch file of the same name (the
  /// writers choose the format by extension), then stored.
  template <typename Writer>
  void viaFile(const std::string& target, const std::string& name, Writer&& writer) {
    const fs::path scratch = fs::temp_directory_path() / ("fuzz_make_seeds_" + name);
    writer(scratch);
    write(target, name, readFile(scratch));
    fs::remove(scratch);
  }

  static std::string readFile(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(ErrorKind::kNotFound, path.string(), "cannot read");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  fs::path root_;
};

std::string toString(const std::vector<std::uint8_t>& v) { return {v.begin(), v.end()}; }

PointMatrix somePoints(int n) {
  PointMatrix p(n, 4);
  for (int i = 0; i < n; ++i) p.row(i) << 2.0f + 0.5f * float(i), -1.0f + 0.25f * float(i), 0.1f * float(i % 3), float(i % 4) / 4.0f;
  return p;
}

cv::Mat smallImage() {
  cv::Mat img(6, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  img.at<cv::Vec3b>(1, 2) = cv::Vec3b(200, 100, 50);
  return img;
}

std::string encodeImage(const char* ext, const cv::Mat& image) {
  std::vector<std::uint8_t> out;
  cv::imencode(ext, image, out);
  return toString(out);
}

// ---- drivers ---------------------------------------------------------------------------------

void kittiSeeds(Corpus& c) {
  const fs::path raw = "kitti-raw/2011_09_26";
  const fs::path drive = raw / "2011_09_26_drive_0052_sync";
  c.copy("velodyne_bin", "raw_0000000000.bin", drive / "velodyne_points/data/0000000000.bin");
  c.copy("velodyne_bin", "object_000002.bin", "kitti-object/training/velodyne/000002.bin");
  c.copy("velodyne_bin", "three_points.bin", drive / "velodyne_points/data/0000000003.bin", 48);
  c.copy("velodyne_bin", "refused_truncated.bin", drive / "velodyne_points/data/0000000003.bin", 50);

  c.copy("semantic_kitti_label", "000000.label", "semantic-kitti/sequences/00/labels/000000.label");
  c.copy("semantic_kitti_label", "refused_truncated.label", "semantic-kitti/sequences/00/labels/000000.label", 10);

  c.copy("kitti_calib", "calib_cam_to_cam.txt", raw / "calib_cam_to_cam.txt");
  c.copy("kitti_calib", "calib_velo_to_cam.txt", raw / "calib_velo_to_cam.txt");
  c.copy("kitti_calib", "calib_imu_to_velo.txt", raw / "calib_imu_to_velo.txt");
  c.copy("kitti_calib", "object_000002.txt", "kitti-object/training/calib/000002.txt");
  c.copy("kitti_calib", "odometry_calib.txt", "semantic-kitti/sequences/00/calib.txt");
  c.copy("kitti_calib", "seq15_calib.txt", "label-images/sequences/15/calib.txt");

  c.copy("oxts", "0000000000.txt", drive / "oxts/data/0000000000.txt");
  c.copy("oxts", "0000000003.txt", drive / "oxts/data/0000000003.txt");
  c.copy("oxts", "timestamps.txt", drive / "oxts/timestamps.txt");
}

/// LZF as PCL's binary_compressed PCDs hold it, in its simplest valid form: literal runs only.
std::string lzfLiterals(const std::string& raw) {
  std::string out;
  for (std::size_t i = 0; i < raw.size(); i += 32) {
    const std::size_t n = std::min<std::size_t>(32, raw.size() - i);
    out += static_cast<char>(n - 1);
    out += raw.substr(i, n);
  }
  return out;
}

void pointCloudSeeds(Corpus& c) {
  c.copy("pcd", "scan.pcd", "pointcloud/scan.pcd");
  c.viaFile("pcd", "binary.pcd", [](const fs::path& p) { savePointCloud(p, somePoints(5)); });
  c.write("pcd", "ascii_uint8_intensity.pcd",
          "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 1\n"
          "TYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
          "1.5 2 0.25 17\n-3 4.5 1 255\n7 -8 -0.5 0\n");
  {
    // binary_compressed: fields stored one after the other (x x, y y, z z), LZF-compressed.
    const float xyz[3][2] = {{1.0f, 2.0f}, {3.0f, 4.0f}, {0.5f, -0.5f}};
    std::string raw(reinterpret_cast<const char*>(xyz), sizeof xyz);
    const std::string packed = lzfLiterals(raw);
    const std::uint32_t sizes[2] = {static_cast<std::uint32_t>(packed.size()), static_cast<std::uint32_t>(raw.size())};
    c.write("pcd", "binary_compressed.pcd",
            "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n"
            "DATA binary_compressed\n" +
                std::string(reinterpret_cast<const char*>(sizes), sizeof sizes) + packed);
  }

  c.copy("ply", "second.ply", "pointcloud/second.ply");
  c.viaFile("ply", "binary.ply", [](const fs::path& p) { savePointCloud(p, somePoints(5)); });
  c.write("ply", "ascii_with_faces.ply",
          "ply\nformat ascii 1.0\ncomment made by fuzz_make_seeds\nelement vertex 3\nproperty float x\n"
          "property float y\nproperty float z\nproperty uchar intensity\nelement face 1\n"
          "property list uchar int vertex_indices\nend_header\n0 0 0 10\n1 0 0 200\n0 1 0.5 255\n3 0 1 2\n");
  c.write("ply", "ascii_double_reflectance.ply",
          "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
          "property double reflectance\nend_header\n1.25 -2 3 0.5\n4 5 -6 1\n");
}

Frame logFrame(int index) {
  Frame f;
  f.stamp_ns = 1317046250123456789LL + index * 100000000LL;
  f.id = "seed-" + std::to_string(index);
  f.image_bgr = smallImage();
  f.camera.K << 5, 0, 4, 0, 5, 3, 0, 0, 1;
  f.camera.width = 8;
  f.camera.height = 6;
  f.T_camera_lidar.translation() << 0.1, -0.2, 0.3;
  f.points_lidar = somePoints(6);
  for (int i = 0; i < 6; ++i) f.point_labels.emplace_back(static_cast<std::uint8_t>(i % 3));
  f.pixel_labels = cv::Mat(6, 8, CV_8UC1, cv::Scalar(1));
  Pose pose;
  pose.T_world_lidar.translation() << 10.0 * index, 20, 1;
  pose.covariance.diagonal().setConstant(0.01);
  pose.source = "oxts";
  pose.enu_origin = GeoPoint{49.011, 8.422, 112.0};
  f.pose = pose;
  return f;
}

void logSeeds(Corpus& c) {
  SourceInfo info;
  info.format = "kitti-raw";
  info.path = "2011_09_26_drive_0052_sync";
  info.has_images = info.has_scans = info.has_poses = true;
  info.pose_source = "oxts";
  info.geo_origin = GeoPoint{49.011, 8.422, 112.0};
  info.calibration_summary = "fx=5 fy=5";
  const auto record = [&](LogImageCodec codec, int frames, const SourceInfo& source) {
    return [=](const fs::path& p) {
      LogWriter writer(p, source, codec);
      for (int i = 0; i < frames; ++i) writer.append(logFrame(i));
      if (frames > 0) writer.append(Frame{});  // an empty frame is a valid frame
      writer.close();
    };
  };
  c.viaFile("semmap_log", "png_two_frames.semlog", record(LogImageCodec::kPng, 2, info));
  c.viaFile("semmap_log", "raw_one_frame.semlog", record(LogImageCodec::kRaw, 1, info));
  SourceInfo sim;
  sim.format = "sim";
  sim.true_T_camera_lidar = Eigen::Isometry3d::Identity();
  c.viaFile("semmap_log", "no_frames.semlog", record(LogImageCodec::kPng, 0, sim));
}

// ---- pipeline --------------------------------------------------------------------------------

/// An expert of constant classifiers (as in tests/pipeline/model_test.cpp), with a two-vector
/// exact bank and, when `fast`, a reduced-set bank.
Expert seedExpert(ExpertKind kind, Branch branch, std::vector<int> columns, const std::vector<const char*>& targets,
                  bool fast) {
  const ClassSet& cs = ClassSet::defaultSet();
  Expert e;
  e.kind = kind;
  e.branch = branch;
  e.columns = std::move(columns);
  const auto d = static_cast<Eigen::Index>(e.columns.size());
  e.scaling.offset = Eigen::VectorXf::Zero(d);
  e.scaling.scale = Eigen::VectorXf::Ones(d);
  e.exact.basis = SampleMatrix::Ones(2, d);
  if (fast) e.fast.basis = SampleMatrix::Zero(1, d);
  for (const char* name : targets) {
    TargetClassifier t;
    t.target = *cs.find(name);
    t.platt = PlattSigmoid{-1.0, 0.0};
    t.params = SvmParams{1.0, 0.5};
    t.train_positives = 10;
    t.train_negatives = 20;
    e.classifiers.push_back(t);
    RbfFunction f;
    f.gamma = 0.5;
    f.bias = 0.1;
    f.basis_index = {0, 1};
    f.weight = Eigen::VectorXd::Constant(2, 0.25);
    e.exact.functions.push_back(f);
    if (fast) {
      RbfFunction g = f;
      g.basis_index = {0};
      g.weight = Eigen::VectorXd::Constant(1, 0.5);
      e.fast.functions.push_back(g);
    }
  }
  return e;
}

std::string modelFile(const ModelContents& contents) {
  std::ostringstream out;
  Model::fromContents(contents).write(out);
  return out.str();
}

void modelSeeds(Corpus& c) {
  ModelContents one;
  one.provenance = {"2024-01-01T00:00:00Z", "fuzz_make_seeds", "hand-made", "0.1.0"};
  one.experts.push_back(seedExpert(ExpertKind::kGeometry, Branch::kGround, {0, 3}, {"tarmac", "grass"}, false));
  c.write("model", "one_expert.smm", modelFile(one));

  ModelContents two = one;
  two.experts.push_back(seedExpert(ExpertKind::kAppearance, Branch::kNonGround, {6, 7}, {"wall", "vehicle"}, true));
  two.experts.back().pooling_weight = 0.5f;
  c.write("model", "two_experts_fast.smm", modelFile(two));
  c.write("model", "default_no_experts.smm", modelFile(ModelContents{}));
}

// ---- mapstore --------------------------------------------------------------------------------

LabelledScan labelledScan() {
  const auto leaves = static_cast<Eigen::Index>(ClassSet::defaultSet().numLeaves());
  LabelledScan scan;
  scan.points_lidar = somePoints(8);
  scan.posterior.setConstant(8, leaves, 0.5f / static_cast<float>(leaves - 1));
  for (int i = 0; i < 8; ++i) {
    scan.posterior(i, i % 3) = 0.5f;
    scan.class_id.emplace_back(static_cast<std::uint8_t>(i % 3));
    scan.source_index.push_back(static_cast<std::uint32_t>(i));
    scan.segment_id.push_back(-1);
  }
  return scan;
}

void mapstoreSeeds(Corpus& c) {
  const VoxelGrid grid(0.1, 64.0);
  const std::size_t leaves = ClassSet::defaultSet().numLeaves();
  Eigen::Isometry3d T_map_lidar = Eigen::Isometry3d::Identity();
  T_map_lidar.translation() << 30, 20, 1.5;
  const FrameVoxels hits = aggregateScan(labelledScan(), T_map_lidar, grid, leaves, {0.5, 60.0, false});
  const FrameVoxels rays = aggregateScan(labelledScan(), T_map_lidar, grid, leaves, {0.5, 60.0, true});
  c.write("frame_voxels", "hits.smfv", toString(encode(hits)));
  c.write("frame_voxels", "ray_cast.smfv", toString(encode(rays)));

  Tile tile(1, grid.tileOf(rays.voxels.front().index), grid);
  tile.apply(rays, freeVoxels(rays, grid.resolution_m()), FusionParams{}, leaves, 1);
  c.write("tile", "one_frame.smtb", toString(tile.serialise()));
  tile.apply(hits, {}, FusionParams{}, leaves, 2);
  c.write("tile", "two_frames.smtb", toString(tile.serialise()));
  c.write("tile_stats", "stats.bin", toString(tile.statsBlob(ClassSet::defaultSet())));
}

// ---- api -------------------------------------------------------------------------------------

void httpSeeds(Corpus& c) {
  c.write("request_head", "get_nearest.txt",
          "GET /v1/nearest?class=pavement&x=1.5&y=-2&k=3 HTTP/1.1\r\nHost: localhost:8080\r\n"
          "User-Agent: robot/1.0\r\nAccept: application/json\r\nRange: bytes=0-10\r\n\r\n");
  c.write("request_head", "post_frame.txt",
          "POST /v1/frames HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer abc.def\r\n"
          "Content-Type: application/json\r\nContent-Length: 1234\r\nExpect: 100-continue\r\n"
          "Content-Encoding: identity\r\n\r\n");
  c.write("request_head", "options_http10.txt", "OPTIONS /v1/voxels HTTP/1.0\r\nOrigin: http://example.org\r\n\r\n");
  c.write("request_head", "refused_incomplete.txt", "GET /v1/map HTTP/1.1\r\nHost: a\r\nX-Long: ");

  c.write("query", "nearest.txt", "/v1/nearest?class=pavement&x=3&y=2&z=0&k=5&max_distance_m=20&min_confidence=0.1");
  c.write("query", "nearest_wgs84.txt", "/v1/nearest?class=ground&lat=51.752&lon=-1.2577&alt=112&min_patch_m2=0.5");
  c.write("query", "describe.txt", "/v1/describe?x=5&y=0&radius_m=4.5");
  c.write("query", "voxels.txt", "/v1/voxels?bbox=0,-5,14,4,-1,4&class=wall&limit=20&offset=3&min_confidence=0.2");
  c.write("query", "costmap.txt",
          "/v1/costmap?bbox_wgs84=-1.2579,51.7519,-1.2575,51.7521&resolution_m=1&costs=pavement:0,tarmac:254,wall:200"
          "&unknown_cost=100&unlisted_cost=50&format=pgm");
  c.write("query", "export.txt", "/v1/export?format=geojson&bbox=0,-5,14,4&geojson_cell_m=0.5&ascii=1");
  c.write("query", "map_info.txt", "/v1/map");
  c.write("query", "refused_health_encoded.txt", "/v1/health?x%3D=1+2&%41=%zz");

  const auto scan = [] {
    const PointMatrix p = somePoints(3);
    return std::string(reinterpret_cast<const char*>(p.data()), static_cast<std::size_t>(p.size()) * sizeof(float));
  }();
  const std::string png = encodeImage(".png", smallImage());
  using nlohmann::json;
  const json identity = json::array({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1});
  json meta = {{"stamp_ns", 1234567890123LL},
               {"id", "robot-1/000001"},
               {"camera", {{"K", {5, 0, 4, 0, 5, 3, 0, 0, 1}}, {"width", 8}, {"height", 6}, {"distortion", {0, 0, 0, 0, 0}}}},
               {"T_camera_lidar", identity},
               {"pose", {{"T_world_lidar", json::array({1, 0, 0, 10, 0, 1, 0, 20, 0, 0, 1, 1, 0, 0, 0, 1})}}},
               {"image", {{"encoding", "png"}}},
               {"scan", {{"encoding", "xyzi_f32le"}, {"points", 3}}}};
  json body = meta;
  body["image"]["data"] = api::base64Encode(png);
  body["scan"]["data"] = api::base64Encode(scan);
  c.write("frame_json", "png.json", body.dump());
  json jpeg = body;
  jpeg["image"] = {{"encoding", "jpeg"}, {"data", api::base64Encode(encodeImage(".jpg", smallImage()))}};
  jpeg["pose"] = {{"position_wgs84", {50.001, 10.002, 101.5}},
                  {"orientation_enu_xyzw", {0, 0, 0.7071068, 0.7071068}},
                  {"covariance", std::vector<double>(36, 0.0)}};
  c.write("frame_json", "jpeg_wgs84.json", jpeg.dump());
  json raw = body;
  const cv::Mat img = smallImage();
  raw["image"] = {{"encoding", "bgr8"}, {"width", 8}, {"height", 6},
                  {"data", api::base64Encode(std::string(reinterpret_cast<const char*>(img.data), img.total() * 3))}};
  c.write("frame_json", "bgr8.json", raw.dump());
  json scan_only = body;
  scan_only.erase("image");
  scan_only.erase("camera");
  c.write("frame_json", "scan_only.json", scan_only.dump());

  const std::string sep(fuzz::kPartSeparator);
  c.write("frame_parts", "png.parts", meta.dump() + sep + png + sep + scan);
  json meta_scan_only = meta;
  meta_scan_only.erase("image");
  meta_scan_only.erase("camera");
  c.write("frame_parts", "scan_only.parts", meta_scan_only.dump() + sep + sep + scan);
}

// ---- read back -------------------------------------------------------------------------------

/// Reads a seed the way its fuzz target does; throws semmap::Error when the reader refuses it.
using SeedReader = std::function<void(const fs::path& path, const std::string& bytes)>;

std::map<std::string, SeedReader> seedReaders() {
  const auto bytesOf = [](const std::string& s) {
    return std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  };
  const auto cloud = [](const fs::path& p, const std::string&) { loadPointCloud(p); };
  return {
      {"velodyne_bin", [=](const fs::path& p, const std::string& b) { decodeVelodyneScan(bytesOf(b), p.string()); }},
      {"semantic_kitti_label", [](const fs::path& p, const std::string& b) { readSemanticKittiLabels(p, b.size() / 4); }},
      {"kitti_calib", [](const fs::path& p, const std::string&) { KittiCalibFile::read(p); }},
      {"oxts",
       [](const fs::path& p, const std::string&) {
         if (p.filename() == "timestamps.txt") readKittiTimestamps(p); else readOxtsFile(p);
       }},
      {"pcd", cloud},
      {"ply", cloud},
      {"semmap_log",
       [](const fs::path& p, const std::string&) {
         const auto log = openSemmapLog(p);
         for (std::size_t i = 0; i < log->size(); ++i) log->frame(i);
       }},
      {"model",
       [](const fs::path& p, const std::string& b) {
         std::istringstream in(b);
         Model::read(in, p.string());
       }},
      {"frame_voxels", [=](const fs::path& p, const std::string& b) { decode(bytesOf(b), p.string()); }},
      {"tile",
       [=](const fs::path& p, const std::string& b) {
         const VoxelGrid grid(0.1, 64.0);
         Tile(1, TileKey{0, 0}, grid).restore(bytesOf(b), p.string());
       }},
      {"request_head",
       [](const fs::path& p, const std::string& b) {
         if (const auto refused = api::checkHead(b, api::HeadLimits{}).rejection)
           throw Error(ErrorKind::kInvalidArgument, p.string(), refused->message);
       }},
      {"frame_json", [](const fs::path&, const std::string& b) { api::decodeFrameJson(b, fuzz::frameDecodeContext()); }},
      {"frame_parts",
       [](const fs::path&, const std::string& b) { api::decodeFrameParts(fuzz::splitParts(b), fuzz::frameDecodeContext()); }},
  };
}

/// Every seed of the corpora that have a reader here (query's needs a map: fuzz_query.cpp;
/// tile_stats' reader refuses nothing).
/// Returns the number of seeds that did not behave as their names say.
int checkSeeds(const fs::path& root) {
  int wrong = 0;
  for (const auto& [target, read] : seedReaders()) {
    for (const auto& entry : fs::directory_iterator(root / target)) {
      const bool should_refuse = entry.path().filename().string().rfind("refused_", 0) == 0;
      std::string why;
      try {
        read(entry.path(), Corpus::readFile(entry.path()));
      } catch (const Error& e) {
        why = e.what();
      }
      if (should_refuse == why.empty()) {
        std::fprintf(stderr, "fuzz_make_seeds: %s was %s%s\n", entry.path().c_str(), why.empty() ? "accepted" : "refused: ",
                     why.c_str());
        ++wrong;
      }
    }
  }
  return wrong;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <corpus dir>\n", argv[0]);
    return 2;
  }
  try {
    Corpus corpus(argv[1]);
    kittiSeeds(corpus);
    pointCloudSeeds(corpus);
    logSeeds(corpus);
    modelSeeds(corpus);
    mapstoreSeeds(corpus);
    httpSeeds(corpus);
    return checkSeeds(argv[1]) == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_make_seeds: %s\n", e.what());
    return 1;
  }
}

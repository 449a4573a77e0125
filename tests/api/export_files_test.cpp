#include "api/export_files.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/error.hpp"
#include "tests/api/map_fixture.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::api {
namespace {

/// Points TMPDIR (std::filesystem::temp_directory_path) at a folder of this test's own while it
/// lives, so that export folders of tests running in parallel are not counted.
class OwnTmpdir {
 public:
  explicit OwnTmpdir(const std::string& name) : previous_(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "") {
    ::setenv("TMPDIR", test::tempDir(name).c_str(), 1);
  }
  ~OwnTmpdir() {
    if (previous_.empty()) ::unsetenv("TMPDIR");
    else ::setenv("TMPDIR", previous_.c_str(), 1);
  }

 private:
  std::string previous_;
};

std::size_t exportFoldersLeft() {
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::temp_directory_path()))
    if (e.path().filename().string().rfind("semmap-export-", 0) == 0) ++n;
  return n;
}

TEST(ExportToMemory, ReadsBackTheFilesAndLeavesNothingBehind) {
  const auto fixture = test::makeTestMap("export-files");
  const OwnTmpdir tmp("export-files-tmp");
  const std::size_t before = exportFoldersLeft();
  ExportOptions options;
  options.binary = false;
  const ExportedFiles files = exportToMemory(*fixture.map, ExportFormat::kPly, "map.ply", options, 64u << 20);
  ASSERT_EQ(files.files.size(), 1u);
  EXPECT_EQ(files.files[0].name, "map.ply");
  EXPECT_EQ(files.files[0].bytes.rfind("ply\n", 0), 0u);
  EXPECT_GT(files.result.voxels, 0u);
  EXPECT_EQ(&files.bySuffix(".ply"), &files.files[0]);
  EXPECT_THROW(files.bySuffix(".yaml"), Error);
  EXPECT_EQ(exportFoldersLeft(), before);
}

TEST(ExportToMemory, RefusesExportsAboveTheLimitAndStillCleansUp) {
  const auto fixture = test::makeTestMap("export-limit");
  const OwnTmpdir tmp("export-limit-tmp");
  const std::size_t before = exportFoldersLeft();
  try {
    exportToMemory(*fixture.map, ExportFormat::kPly, "map.ply", {}, 1000);
    ADD_FAILURE() << "a large export passed a 1000-byte limit";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "bbox");
  }
  EXPECT_EQ(exportFoldersLeft(), before);
}

TEST(PgmToPng, KeepsEveryPixel) {
  std::string pgm = "P5\n3 2\n255\n";
  const unsigned char pixels[6] = {0, 100, 205, 255, 1, 254};
  pgm.append(reinterpret_cast<const char*>(pixels), 6);
  const std::string png = pgmToPng(pgm);
  const cv::Mat raw(1, static_cast<int>(png.size()), CV_8UC1, const_cast<char*>(png.data()));
  const cv::Mat img = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(img.type(), CV_8UC1);
  ASSERT_EQ(img.size(), cv::Size(3, 2));
  for (int i = 0; i < 6; ++i) EXPECT_EQ(img.at<std::uint8_t>(i / 3, i % 3), pixels[i]) << i;
  EXPECT_THROW(pgmToPng("not an image"), Error);
}

}  // namespace
}  // namespace semmap::api

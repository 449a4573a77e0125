// `semmap ingest` identifies a frame by its source and stamp: re-running an ingest, spelling the
// source another way or labelling it with another model resumes without loading, labelling or
// fusing a frame the map already holds; a failing ingest says where it stopped.
#include <sys/wait.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "mapstore/semantic_map.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

namespace fs = std::filesystem;

std::string semmapBinary() {
  const char* dir = std::getenv("SEMMAP_BUILD_DIR");
  return dir ? std::string(dir) + "/server/semmap" : std::string();
}

struct CommandRun {
  int code = -1;
  std::string output;  // stdout and stderr
};

/// Runs `command` through the shell in `cwd`, with stderr folded into the output.
CommandRun shell(const std::string& cwd, const std::string& command) {
  CommandRun r;
  FILE* pipe = ::popen(("cd '" + cwd + "' && " + command + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) r.output.append(buf, n);
  const int status = ::pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

/// The shipped three-frame KITTI raw sample, copied (with its calibration) into a fresh folder.
std::string copyOfSample(const std::string& tag) {
  const std::string dir = test::tempDir(tag);
  fs::copy(test::sourceDir() + "/data/sample/kitti-raw/2011_09_26", dir + "/2011_09_26", fs::copy_options::recursive);
  return dir;
}

void spoil(const fs::path& file) { std::ofstream(file, std::ios::binary | std::ios::trunc) << "not a frame"; }

std::int64_t framesIn(const std::string& map_path) {
  auto map = SemanticMap::open(map_path, MapOptions{});
  return map->info().frames;
}

const char* const kDrive = "2011_09_26/2011_09_26_drive_0052_sync";

TEST(IngestResume, KnownFramesAreSkippedBeforeTheyAreLoadedHoweverTheSourceIsSpeltAndWhateverTheModel) {
  const std::string semmap = semmapBinary();
  if (semmap.empty() || !fs::exists(semmap)) GTEST_SKIP() << "semmap not built ($SEMMAP_BUILD_DIR)";
  const std::string model = test::sourceDir() + "/models/default.smm";
  const std::string dir = copyOfSample("ingest-resume");
  const CommandRun first = shell(dir, semmap + " ingest " + kDrive + " --model " + model + " --map map.db");
  ASSERT_EQ(first.code, 0) << first.output;
  ASSERT_EQ(framesIn(dir + "/map.db"), 3);

  // The images and scans of frames 1 and 2 are now unreadable (frame 0's the source reads when
  // it opens): a resume that loaded them would fail.
  for (const char* modality : {"image_02", "velodyne_points"})
    for (const auto& f : fs::directory_iterator(dir + "/" + kDrive + "/" + modality + "/data"))
      if (f.path().stem() != "0000000000") spoil(f.path());
  const std::string absolute = dir + "/" + kDrive + "/";  // absolute, with a trailing slash
  const CommandRun again = shell(dir, semmap + " ingest " + absolute + " --model " + model + " --map map.db");
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("0 frames fused"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("3 already in the map"), std::string::npos) << again.output;

  // Another model (another file, so another run): the frames are still the same frames.
  fs::copy_file(model, dir + "/other.smm");
  const CommandRun other = shell(dir, semmap + " ingest ./" + std::string(kDrive) + " --model other.smm --map map.db");
  EXPECT_EQ(other.code, 0) << other.output;
  EXPECT_NE(other.output.find("3 already in the map"), std::string::npos) << other.output;
  EXPECT_EQ(framesIn(dir + "/map.db"), 3);
}

TEST(IngestResume, AFailingIngestSaysWhereItStoppedAndNeverReportsAllDone) {
  const std::string semmap = semmapBinary();
  if (semmap.empty() || !fs::exists(semmap)) GTEST_SKIP() << "semmap not built ($SEMMAP_BUILD_DIR)";
  const std::string dir = copyOfSample("ingest-stops");
  spoil(dir + "/" + kDrive + "/velodyne_points/data/0000000002.bin");
  const CommandRun r = shell(dir, semmap + " ingest " + kDrive + " --model " + test::sourceDir() +
                               "/models/default.smm --map map.db");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("ingest: stopped at 2/3"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("100%"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("0000000002.bin"), std::string::npos) << "the error names the bad file\n" << r.output;
  EXPECT_EQ(framesIn(dir + "/map.db"), 2);  // the frames before it are kept
}

}  // namespace
}  // namespace semmap

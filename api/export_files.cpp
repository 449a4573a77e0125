#include "api/export_files.hpp"

#include <stdlib.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

/// A mkdtemp folder removed on destruction.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "semmap-export-XXXXXX").string();
    if (!::mkdtemp(pattern.data()))
      throw Error(ErrorKind::kIo, "export", std::string("cannot create a temporary folder: ") + std::strerror(errno));
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

std::string readAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw Error(ErrorKind::kIo, "export", "cannot read back an exported file");
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

}  // namespace

const ExportedFile& ExportedFiles::bySuffix(const std::string& suffix) const {
  for (const ExportedFile& f : files)
    if (f.name.size() >= suffix.size() && f.name.compare(f.name.size() - suffix.size(), suffix.size(), suffix) == 0)
      return f;
  throw Error(ErrorKind::kInternal, "export", "the export wrote no " + suffix + " file");
}

ExportedFiles exportToMemory(const SemanticMap& map, ExportFormat format, const std::string& file_name,
                             const ExportOptions& options, std::size_t max_bytes) {
  const TempDir dir;
  ExportedFiles out;
  out.result = exportMap(map, format, (dir.path() / file_name).string(), options);
  std::uintmax_t total = 0;
  for (const std::string& f : out.result.files) {
    std::error_code ec;
    total += std::filesystem::file_size(f, ec);
    if (ec) throw Error(ErrorKind::kIo, "export", "an exported file vanished");
  }
  if (total > max_bytes)
    throw Error(ErrorKind::kInvalidArgument, "bbox",
                "the export would be " + std::to_string(total >> 20) + " MB; the limit is " +
                    std::to_string(max_bytes >> 20) + " MB (export a smaller bbox)");
  for (const std::string& f : out.result.files)
    out.files.push_back(ExportedFile{std::filesystem::path(f).filename().string(), readAll(f)});
  return out;
}

std::string pgmToPng(const std::string& pgm) {
  const cv::Mat raw(1, static_cast<int>(pgm.size()), CV_8UC1, const_cast<char*>(pgm.data()));
  const cv::Mat image = cv::imdecode(raw, cv::IMREAD_GRAYSCALE);
  if (image.empty()) throw Error(ErrorKind::kInternal, "costmap", "the exported PGM could not be decoded");
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", image, png)) throw Error(ErrorKind::kInternal, "costmap", "PNG encoding failed");
  return std::string(png.begin(), png.end());
}

}  // namespace semmap::api

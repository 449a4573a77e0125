#include "api/costmap_codec.hpp"

#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

constexpr std::uint8_t kUnknown = 255;

/// North-up image of occupancy pixels.
cv::Mat occupancyImage(const Costmap& c) {
  cv::Mat image(c.height, c.width, CV_8UC1);
  for (int row = 0; row < c.height; ++row) {
    const std::size_t src = static_cast<std::size_t>(c.height - 1 - row) * static_cast<std::size_t>(c.width);
    auto* dst = image.ptr<std::uint8_t>(row);
    for (int col = 0; col < c.width; ++col) dst[col] = occupancyPixel(c.cells[src + static_cast<std::size_t>(col)]);
  }
  return image;
}

void checkShape(const Costmap& c) {
  if (c.width <= 0 || c.height <= 0 ||
      c.cells.size() != static_cast<std::size_t>(c.width) * static_cast<std::size_t>(c.height))
    throw Error(ErrorKind::kInternal, "costmap", "cell count does not match width x height");
}

std::string formatDouble(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

}  // namespace

std::uint8_t occupancyPixel(std::uint8_t cost) {
  if (cost == kUnknown) return kUnknown;
  return static_cast<std::uint8_t>(std::lround(static_cast<double>(cost) * 100.0 / 254.0));
}

std::string encodeCostmapPgm(const Costmap& costmap) {
  checkShape(costmap);
  const cv::Mat image = occupancyImage(costmap);
  std::string out = "P5\n# semmap costmap: ROS map_server raw mode (0 free .. 100 lethal, 255 unknown)\n" +
                    std::to_string(costmap.width) + " " + std::to_string(costmap.height) + "\n255\n";
  out.reserve(out.size() + costmap.cells.size());
  for (int row = 0; row < image.rows; ++row) out.append(image.ptr<char>(row), static_cast<std::size_t>(image.cols));
  return out;
}

std::string encodeCostmapPng(const Costmap& costmap) {
  checkShape(costmap);
  std::vector<std::uint8_t> bytes;
  if (!cv::imencode(".png", occupancyImage(costmap), bytes))
    throw Error(ErrorKind::kInternal, "costmap", "PNG encoding failed");
  return std::string(bytes.begin(), bytes.end());
}

std::string encodeCostmapYaml(const Costmap& costmap, const std::string& image_name) {
  return "image: " + image_name + "\nmode: raw\nresolution: " + formatDouble(costmap.resolution_m) + "\norigin: [" +
         formatDouble(costmap.origin_enu.x()) + ", " + formatDouble(costmap.origin_enu.y()) +
         ", 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
}

}  // namespace semmap::api

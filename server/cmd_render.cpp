// `semmap render PATH --frame N --out F.png [--color depth|label|intensity]`: a picture of one
// frame for checking a dataset or a calibration by eye.
#include <cstdio>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "drivers/overlay.hpp"
#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

int runRender(const std::vector<std::string>& args) {
  cli::ArgParser parser("semmap render",
                        "Draw one frame: the scan projected onto its image (coloured dots), a bird's-eye view when the "
                        "frame has no image, or the pixel labels over the image for labelled images.");
  parser.positional("PATH", "dataset folder, file, semmap log or sim: URI")
      .option("--frame", "N", "0-based position of the frame in the source", "0")
      .option("--out", "F.png", "image file to write (PNG or JPEG by extension)")
      .option("--color", "MODE", "dot colours: depth, label (ground truth classes) or intensity", "depth")
      .option("--dot", "PX", "dot radius in pixels", "1");
  addSourceFlags(parser);
  parser.epilog("example:\n  semmap render ../shared/data/kitti-object --frame 1 --out /tmp/object1.png --color label");
  if (!parser.parse(args)) return 0;
  const std::string out_path = parser.get("--out");
  const long long index = parser.getInt("--frame");
  const long long dot = parser.getInt("--dot");
  if (index < 0) throw cli::UsageError("--frame: must be >= 0");
  if (dot < 0 || dot > 20) throw cli::UsageError("--dot: must be in 0..20");
  OverlayOptions options;
  options.color = parseDotColor(parser.get("--color"), "--color");
  options.dot_radius_px = static_cast<int>(dot);

  const auto source = openSource(parser.get("PATH"), sourceOptionsFromFlags(parser));
  if (static_cast<std::size_t>(index) >= source->size())
    throw Error(ErrorKind::kNotFound, "--frame", std::to_string(index) + " is beyond the source's " +
                                                    std::to_string(source->size()) + " frames");
  const Frame frame = source->frame(static_cast<std::size_t>(index));
  const Rendering rendering = renderFrame(frame, options, ClassSet::defaultSet());
  bool written = false;
  try {
    written = cv::imwrite(out_path, rendering.image_bgr);
  } catch (const cv::Exception& e) {
    throw Error(ErrorKind::kIo, out_path, std::string("cannot write image: ") + e.what());
  }
  if (!written) throw Error(ErrorKind::kIo, out_path, "cannot write image (unknown extension or unwritable folder)");

  if (rendering.kind == "birdseye")
    std::cout << "frame '" << frame.id << "' has no image: rendered a bird's-eye view instead (forward up, "
              << options.birdseye_m_per_px << " m/px, 10 m grid)\n";
  std::cout << "wrote " << out_path << " (" << rendering.kind << ", " << rendering.image_bgr.cols << "x"
            << rendering.image_bgr.rows << ", " << rendering.points_drawn
            << (rendering.kind == "pixel-labels" ? " labelled pixels" : " points drawn") << ")\n";
  return 0;
}

const cli::Registrar kRegisterRender{{"render", "Draw a frame: scan over image, bird's-eye view or labels", runRender}};

}  // namespace
}  // namespace semmap

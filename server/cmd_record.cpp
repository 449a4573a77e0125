// `semmap record PATH --out LOG [--frames A:B]`: capture any source into a semmap log.
#include <charconv>
#include <iostream>
#include <string>
#include <vector>

#include "drivers/log_format.hpp"
#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

struct FrameRange {
  std::size_t begin = 0, end = 0;  // [begin, end)
};

/// "A:B" (half-open, like Python), "A:" (to the end), ":B", or "A" (one frame); clamped to the
/// source's size only at the end, where an empty range is a usage error.
FrameRange parseFrameRange(const std::string& text, std::size_t size) {
  const auto number = [&](const std::string& s, std::size_t fallback) {
    if (s.empty()) return fallback;
    std::size_t v = 0;
    const auto [end, err] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (err != std::errc() || end != s.data() + s.size())
      throw cli::UsageError("--frames: '" + text + "' is not A:B with whole numbers");
    return v;
  };
  FrameRange range;
  const auto colon = text.find(':');
  if (colon == std::string::npos) {
    range.begin = number(text, 0);
    range.end = range.begin + 1;
  } else {
    range.begin = number(text.substr(0, colon), 0);
    range.end = number(text.substr(colon + 1), size);
  }
  range.end = std::min(range.end, size);
  if (range.begin >= range.end)
    throw cli::UsageError("--frames: '" + text + "' selects no frames (the source has " + std::to_string(size) + ")");
  return range;
}

int runRecord(const std::vector<std::string>& args) {
  cli::ArgParser parser("semmap record",
                        "Capture frames of any source (dataset, log, sim: scene) into a semmap log "
                        "(docs/log-format.md) that replays bit for bit.");
  parser.positional("PATH", "dataset folder, file, semmap log or sim: URI")
      .option("--out", "LOG", "log file to write (appears only when the recording completes)")
      .option("--frames", "A:B", "0-based half-open range of frames, e.g. 0:100, 5:, :10, or one frame N")
      .option("--image-codec", "png|raw",
              "how images are stored: png (default; lossless, ~half the size) or raw (version 2 log, "
              "nothing to decode on replay: for feeding semmapd at sensor rate)");
  addSourceFlags(parser);
  parser.epilog("example:\n  semmap record ../shared/data/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync --out drive52.semlog");
  if (!parser.parse(args)) return 0;
  const std::string out_path = parser.get("--out");
  const auto source = openSource(parser.get("PATH"), sourceOptionsFromFlags(parser));
  const FrameRange range = parser.maybe("--frames") ? parseFrameRange(parser.get("--frames"), source->size())
                                                    : FrameRange{0, source->size()};
  if (range.begin >= range.end) throw Error(ErrorKind::kInvalidArgument, parser.get("PATH"), "source has no frames");

  LogImageCodec codec = LogImageCodec::kPng;
  if (parser.maybe("--image-codec")) {
    const std::string c = parser.get("--image-codec");
    if (c == "raw")
      codec = LogImageCodec::kRaw;
    else if (c != "png")
      throw cli::UsageError("--image-codec: '" + c + "' is not png or raw");
  }
  LogWriter writer(out_path, source->info(), codec);
  cli::Progress progress("record", range.end - range.begin);
  for (std::size_t i = range.begin; i < range.end; ++i) {
    writer.append(source->frame(i));
    progress.tick();
  }
  writer.close();
  progress.finish();
  std::cout << "recorded " << writer.framesWritten() << " frames of " << source->info().format << " into " << out_path << "\n";
  return 0;
}

const cli::Registrar kRegisterRecord{{"record", "Capture any source into a semmap log", runRecord}};

}  // namespace
}  // namespace semmap

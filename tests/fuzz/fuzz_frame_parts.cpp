// Fuzz target: multipart frame uploads, POST /v1/frames as multipart/form-data, after httplib
// has split the parts (api/frame_codec.hpp decodeFrameParts). The input layout is
// frame_checks.hpp's splitParts; the multipart framing itself is httplib's, not ours.
#include <cstddef>
#include <cstdint>

#include "api/frame_codec.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/frame_checks.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const semmap::api::FrameDecodeContext context = semmap::fuzz::frameDecodeContext();
  try {
    const semmap::Frame frame =
        semmap::api::decodeFrameParts(semmap::fuzz::splitParts(semmap::fuzz::asText(data, size)), context);
    semmap::fuzz::checkDecodedFrame(frame, context.limits);
  } catch (const semmap::Error&) {
  }
  return 0;
}

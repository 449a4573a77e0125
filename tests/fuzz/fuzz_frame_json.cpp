// Fuzz target: JSON frame uploads, the body of POST /v1/frames as application/json
// (api/frame_codec.hpp decodeFrameJson), with the decode context of tests/api/frame_codec_test.cpp.
#include <cstddef>
#include <cstdint>

#include "api/frame_codec.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/frame_checks.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const semmap::api::FrameDecodeContext context = semmap::fuzz::frameDecodeContext();
  try {
    const semmap::Frame frame = semmap::api::decodeFrameJson(semmap::fuzz::asText(data, size), context);
    semmap::fuzz::checkDecodedFrame(frame, context.limits);
  } catch (const semmap::Error&) {
  }
  return 0;
}

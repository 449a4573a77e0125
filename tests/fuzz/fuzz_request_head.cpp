// Fuzz target: the HTTP request-head guard (api/request_head.hpp scanHead / checkHead), with
// the server's default limits and with the tightest valid ones (so that short inputs reach
// every limit). Properties: a complete head ends in CRLF CRLF within the input; an accepted
// head's sanitised form is accepted again and rebuilds to itself (what httplib is handed is
// exactly what we checked).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "api/request_head.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

using namespace semmap::api;

void check(std::string_view received, const HeadLimits& limits) {
  const HeadScan scan = scanHead(received, limits);
  if (scan.state == HeadScanState::kRejected) FUZZ_CHECK(scan.rejection.status >= 400);
  // GuardedServer passes checkHead only complete heads; it must not trip on anything else either.
  const std::string_view head =
      scan.state == HeadScanState::kComplete ? received.substr(0, scan.head_bytes) : received;
  if (scan.state == HeadScanState::kComplete) {
    FUZZ_CHECK(scan.head_bytes <= received.size() && scan.head_bytes <= limits.max_head_bytes);
    FUZZ_CHECK(head.size() >= 4 && head.substr(head.size() - 4) == "\r\n\r\n");
  }
  const HeadCheck result = checkHead(head, limits);
  if (result.rejection) {
    FUZZ_CHECK(result.rejection->status >= 400 && result.rejection->status < 600);
    return;
  }
  FUZZ_CHECK(result.head.content_length <= limits.max_body_bytes);
  const HeadCheck again = checkHead(result.sanitized, limits);
  FUZZ_CHECK(!again.rejection && again.sanitized == result.sanitized);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view received = semmap::fuzz::asText(data, size);
  check(received, HeadLimits{});
  HeadLimits tight;
  tight.max_request_line_bytes = 64;
  tight.max_header_line_bytes = 64;
  tight.max_header_count = 8;
  tight.max_head_bytes = 256;
  tight.max_body_bytes = 1024;
  FUZZ_CHECK(tight.isValid());
  check(received, tight);
  return 0;
}

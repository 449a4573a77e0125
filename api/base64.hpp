#pragma once
// Strict RFC 4648 base64 (standard alphabet, '=' padding), for binary fields inside JSON
// bodies (images and scans pushed by robots).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace semmap::api {

std::string base64Encode(const std::uint8_t* data, std::size_t size);
inline std::string base64Encode(std::string_view bytes) {
  return base64Encode(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}

/// Decodes; std::nullopt for any character outside the alphabet, bad padding or a length
/// that is not a multiple of 4. Never reads past `text`. `max_decoded_bytes` bounds the
/// output (longer input is refused before any allocation).
std::optional<std::string> base64Decode(std::string_view text, std::size_t max_decoded_bytes);

}  // namespace semmap::api

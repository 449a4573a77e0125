#include "api/auth.hpp"

#include <cctype>
#include <cstdint>

namespace semmap::api {

bool constantTimeEquals(std::string_view expected, std::string_view given) {
  std::uint8_t diff = expected.size() == given.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const std::uint8_t g = i < given.size() ? static_cast<std::uint8_t>(given[i]) : 0;
    diff |= static_cast<std::uint8_t>(static_cast<std::uint8_t>(expected[i]) ^ g);
  }
  // Keep the compiler from turning the loop into an early-exit comparison.
  volatile std::uint8_t sink = diff;
  return sink == 0;
}

std::optional<std::string_view> bearerToken(std::string_view header) {
  constexpr std::string_view kScheme = "bearer ";
  if (header.size() <= kScheme.size()) return std::nullopt;
  for (std::size_t i = 0; i < kScheme.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(header[i])) != kScheme[i]) return std::nullopt;
  std::string_view token = header.substr(kScheme.size());
  while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
  while (!token.empty() && token.back() == ' ') token.remove_suffix(1);
  if (token.empty() || token.find(' ') != std::string_view::npos) return std::nullopt;
  return token;
}

AuthResult checkBearer(std::string_view authorization_header, std::string_view token) {
  if (token.empty()) return AuthResult::kDisabled;
  const auto given = bearerToken(authorization_header);
  if (!given) return AuthResult::kMissing;
  return constantTimeEquals(token, *given) ? AuthResult::kAllowed : AuthResult::kWrong;
}

}  // namespace semmap::api

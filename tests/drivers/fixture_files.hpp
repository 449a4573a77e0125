#pragma once
// Helpers for drivers tests: writable copies of fixtures and the corrupted variants the
// malformed-input tests feed to the parsers (truncated, oversized, NaN-filled, garbage).
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::test {

/// A writable copy of tests/data/<relative> (file or folder) in a fresh temp folder; returns the
/// copy's path (same last component as the fixture).
inline std::filesystem::path copyFixture(const std::string& relative, const std::string& tag) {
  namespace fs = std::filesystem;
  const fs::path source = fixture(relative);
  const fs::path target = fs::path(tempDir(tag)) / fs::path(relative).filename();
  fs::copy(source, target, fs::copy_options::recursive);
  return target;
}

inline std::vector<std::uint8_t> readBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void writeBytes(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

inline void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::trunc) << text;
}

/// Keeps the first `size` bytes of a file.
inline void truncateTo(const std::filesystem::path& path, std::size_t size) { std::filesystem::resize_file(path, size); }

/// Appends `extra` bytes of value `fill`.
inline void appendBytes(const std::filesystem::path& path, std::size_t extra, std::uint8_t fill = 0x2a) {
  std::ofstream out(path, std::ios::binary | std::ios::app);
  out << std::string(extra, static_cast<char>(fill));
}

/// Bytes that are no known format (deterministic).
inline std::vector<std::uint8_t> garbageBytes(std::size_t size) {
  std::vector<std::uint8_t> bytes(size);
  std::uint32_t x = 2463534242u;
  for (auto& b : bytes) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    b = static_cast<std::uint8_t>(x);
  }
  return bytes;
}

/// Expects `f` to throw semmap::Error of `kind` whose message contains `needle`.
inline void expectError(const std::function<void()>& f, ErrorKind kind, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "expected semmap::Error (" << toString(kind) << ") mentioning '" << needle << "', nothing thrown";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), kind) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

}  // namespace semmap::test

#pragma once
// Helpers shared by the libFuzzer targets in tests/fuzz (one fuzz_<name>.cpp per reader).
//
// Contract of every target: feed the bytes to the project's real reader and catch only
// semmap::Error. Any other exception (it escapes and terminates), a crash, a leak, undefined
// behaviour, an allocation above -malloc_limit_mb, a hang or a broken FUZZ_CHECK is a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>

namespace semmap::fuzz {

/// A property of an accepted input that must hold (the reader's documented postcondition).
/// Aborts with the condition's text, which libFuzzer reports as a crash with the input saved.
#define FUZZ_CHECK(condition)                                                                  \
  do {                                                                                         \
    if (!(condition)) {                                                                        \
      std::fprintf(stderr, "FUZZ_CHECK failed at %s:%d: %s\n", __FILE__, __LINE__, #condition); \
      std::abort();                                                                            \
    }                                                                                          \
  } while (false)

inline std::string_view asText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// For readers that only take a path: one file per process, $TMPDIR/fuzz_<name>_<pid><extension>
/// (scripts/fuzz sets TMPDIR to build-fuzz/tmp/<name>), rewritten with each input and removed
/// when the process ends normally (a crash leaves it; libFuzzer keeps the input itself as its
/// crash artefact).
class InputFile {
 public:
  InputFile(const std::string& name, const std::string& extension)
      : path_(std::filesystem::temp_directory_path() /
              ("fuzz_" + name + "_" + std::to_string(::getpid()) + extension)) {}
  ~InputFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  /// Replaces the file's contents; a failed write is a broken fuzzing setup, not a finding in
  /// the reader, so it stops the run with a message instead of testing a stale file.
  const std::filesystem::path& write(std::span<const std::uint8_t> bytes) {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
      std::fprintf(stderr, "fuzz: cannot write %s\n", path_.c_str());
      std::exit(2);
    }
    return path_;
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace semmap::fuzz

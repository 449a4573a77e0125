#pragma once
// Where tests find their data: tiny fixtures checked in under tests/data/, and the real public
// datasets in ../shared/data (override with $SEMMAP_SHARED_DATA).
#include <gtest/gtest.h>

#include <optional>
#include <string>

#include "pipeline/error.hpp"

namespace semmap::test {

/// Runs `f` and returns the Error it throws (fails the test if it throws nothing).
template <typename F>
Error errorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e;
  }
  ADD_FAILURE() << "expected semmap::Error";
  return Error(ErrorKind::kInternal, "", "none thrown");
}

/// The repository root (for tests/data, models/, data/).
std::string sourceDir();
/// tests/data/<relative>.
std::string fixture(const std::string& relative);
/// ../shared/data/<relative> when it exists, std::nullopt otherwise.
std::optional<std::string> sharedData(const std::string& relative = "");
/// A fresh empty temporary directory, removed by the OS eventually (under $TMPDIR).
std::string tempDir(const std::string& tag);
/// The `semmap` CLI of this build: $SEMMAP_BUILD_DIR/server/semmap (set by ctest), else found
/// from the running test binary (<build>/tests/<suite>/...), for runs by hand.
std::string semmapBinary();
/// `s` in single quotes for a shell command line (test paths hold no quotes).
std::string shellQuote(const std::string& s);
/// Runs `semmap ARGS` (ARGS as on a shell command line); returns its exit code (-1 when it did
/// not exit normally) and its stdout + stderr in `output`.
int runSemmap(const std::string& args, std::string* output);

}  // namespace semmap::test

/// Skips the current test with a clear message when ../shared/data/<rel> is missing;
/// otherwise declares `const std::string var` holding its path.
#define SEMMAP_SHARED_OR_SKIP(var, rel)                                                       \
  const auto var##_opt = ::semmap::test::sharedData(rel);                                     \
  if (!var##_opt) GTEST_SKIP() << "shared dataset '" << (rel) << "' not found (expected in "  \
                               << "../shared/data or $SEMMAP_SHARED_DATA); skipping real-data test"; \
  const std::string var = *var##_opt

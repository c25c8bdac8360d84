#pragma once
// Access to ../shared/data for tests. Under CI=true a missing folder is a failure (CI must have it);
// elsewhere the test is skipped.

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace mm::test {

inline std::filesystem::path shared_dir() { return MM_SHARED_DIR; }

inline bool running_in_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

}  // namespace mm::test

/// Use at the top of a test: `MM_REQUIRE_SHARED(path)` with a path relative to shared/data.
#define MM_REQUIRE_SHARED(relative)                                                        \
  const std::filesystem::path mm_shared_path = mm::test::shared_dir() / "data" / (relative); \
  if (!std::filesystem::exists(mm_shared_path)) {                                          \
    if (mm::test::running_in_ci()) {                                                       \
      FAIL() << "shared data missing under CI: " << mm_shared_path;                        \
    } else {                                                                               \
      GTEST_SKIP() << "shared data not found: " << mm_shared_path;                         \
    }                                                                                      \
  }

// Locating ../shared/data for tests. Tests that need it call shared_data_or_skip(), which returns an
// empty string (and warns) when the folder is absent, so a fresh clone skips them cleanly.
#pragma once
#include <filesystem>
#include <string>

namespace gss::test {

// The shared data folder (GSS_SHARED_DATA env var overrides the configured path), or "" if absent.
std::string shared_data_dir();

// Path under the shared data folder, or "" after printing a skip message when it is absent.
std::string shared_data_or_skip(const std::string& relative);

}  // namespace gss::test

// Use at the top of a TEST_CASE: binds `path` or returns from the test with a warning.
#define GSS_REQUIRE_SHARED(path, relative)                                        \
  const std::string path = ::gss::test::shared_data_or_skip(relative);            \
  if (path.empty()) {                                                             \
    WARN("skipped: ../shared/data/" << relative << " is absent");                 \
    return;                                                                       \
  }

namespace gss::test {

// A fresh, empty folder under the system temp dir, unique per process so parallel ctest runs do not collide;
// removed when the process exits (kept with GSS_KEEP_SCRATCH=1).
std::filesystem::path scratch_dir(const std::string& name);

}  // namespace gss::test

#include "support/test_data.h"

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

namespace gss::test {

std::string shared_data_dir() {
  const char* env = std::getenv("GSS_SHARED_DATA");
  std::filesystem::path dir = env && *env ? env : GSS_SHARED_DATA;
  std::error_code ec;
  return std::filesystem::is_directory(dir, ec) ? dir.string() : std::string();
}

std::string shared_data_or_skip(const std::string& relative) {
  const std::string dir = shared_data_dir();
  if (dir.empty()) return {};
  std::filesystem::path p = std::filesystem::path(dir) / relative;
  std::error_code ec;
  return std::filesystem::exists(p, ec) ? p.string() : std::string();
}

}  // namespace gss::test

namespace gss::test {

namespace {

// Scratch folders go when the test process ends (each ctest case is a process of its own), so failed or
// interrupted cases leave nothing in the temp dir either; GSS_KEEP_SCRATCH=1 keeps them for a look.
struct ScratchFolders {
  std::vector<std::filesystem::path> made;
  ~ScratchFolders() {
    const char* keep = std::getenv("GSS_KEEP_SCRATCH");
    if (keep && std::string(keep) == "1") return;
    for (const auto& dir : made) {
      std::error_code ec;
      std::filesystem::permissions(dir, std::filesystem::perms::owner_all, std::filesystem::perm_options::add, ec);
      std::filesystem::remove_all(dir, ec);
    }
  }
};
ScratchFolders scratch_folders;

}  // namespace

std::filesystem::path scratch_dir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  scratch_folders.made.push_back(dir);
  return dir;
}

}  // namespace gss::test

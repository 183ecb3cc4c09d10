// Builds OpenCL programs from the embedded cl/ sources and caches the device binaries on disk, keyed by
// device, driver, build options and source hash, so a second start does not recompile. A corrupt or stale
// cache entry is ignored and rebuilt. Build errors carry the device's build log, whose file names and line
// numbers point into cl/ (each source is compiled after a #line marker).
#pragma once
#include <CL/cl.h>

#include <filesystem>
#include <map>
#include <set>
#include <mutex>
#include <string>

#include "runtime/cl_handle.h"
#include "gsscale/devices.h"

namespace gss {

class ProgramCache {
 public:
  ProgramCache(cl_context context, const DeviceInfo& device);

  // The program built from cl/<file> (preceded by cl/common.cl) with these options. Cached in memory and on disk.
  // A line `#include "name.cl"` in a source is replaced by that source (embedded, or from GSS_KERNEL_DIR),
  // once per program, with #line markers so that build logs name the file and line.
  cl_program get(const std::string& file, const std::string& options);

  // Where binaries go: $GSS_CACHE_DIR, else $XDG_CACHE_HOME/gsscale, else ~/.cache/gsscale. Empty path = no disk cache.
  static std::filesystem::path cache_dir();
  // Counters for tests: how many programs were compiled from source and loaded from disk.
  int source_builds() const { return source_builds_; }
  int binary_loads() const { return binary_loads_; }

 private:
  std::string source_text(const std::string& file) const;
  std::string expanded_source(const std::string& file, std::set<std::string>& included) const;
  ClProgram build_from_source(const std::string& source, const std::string& options, const std::string& file);
  ClProgram load_binary(const std::filesystem::path& path, const std::string& options);
  void store_binary(cl_program program, const std::filesystem::path& path);

  cl_context context_;
  DeviceInfo device_;
  std::mutex mutex_;
  std::map<std::string, ClProgram> programs_;  // key: file + options
  int source_builds_ = 0, binary_loads_ = 0;
};

}  // namespace gss

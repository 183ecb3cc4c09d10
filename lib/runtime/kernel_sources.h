// The OpenCL C sources of cl/, embedded at build time by cl/embed.cmake.
#pragma once
#include <string_view>
#include <vector>

namespace gss {

struct KernelSource {
  std::string_view name;  // file name in cl/, e.g. "project.cl"
  std::string_view text;
};

const std::vector<KernelSource>& embedded_kernel_sources();

// More sources looked up after the library's own, by name: the developer tools (apps/devtools) embed
// their kernels apart so libgsscale ships the pipeline's only. `more` must outlive every context; adding
// the same table twice adds it once.
void add_kernel_sources(const std::vector<KernelSource>& more);
const KernelSource* find_kernel_source(std::string_view name);

}  // namespace gss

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

}  // namespace gss

// gsscale-info: the OpenCL platforms and devices this machine has, what each can do, and which one gsscale picks.
#include <cstdio>

#include <gsscale/context.h>
#include <gsscale/devices.h>

#include "app_common.h"

int main(int argc, char** argv) {
  CLI::App app("List OpenCL devices and the one gsscale would use", "gsscale-info");
  std::string device;
  gss::app::add_device_option(app, device);
  return gss::app::run(app, argc, argv, [&] {
    const auto devices = gss::list_device_info();
    if (devices.empty()) {
      std::printf("no OpenCL devices\n");
    }
    for (const auto& d : devices) {
      std::printf("[%d] %s\n", d.index, d.label.c_str());
      std::printf("    type               %s\n", d.type_name.c_str());
      std::printf("    version            %s (driver %s)\n", d.version.c_str(), d.driver_version.c_str());
      std::printf("    OpenCL C           %s\n", d.opencl_c_version.c_str());
      std::printf("    global memory      %s (largest allocation %s)\n", gss::format_bytes(d.global_mem_bytes).c_str(),
                  gss::format_bytes(d.max_alloc_bytes).c_str());
      std::printf("    local memory       %s\n", gss::format_bytes(d.local_mem_bytes).c_str());
      std::printf("    compute units      %u, max work-group %zu, float vector width %u\n", d.compute_units,
                  d.max_work_group_size, d.preferred_float_width);
      std::printf("    fp64               %s\n", d.fp64 ? "yes" : "no");
      std::printf("    64-bit atomics     %s\n", d.int64_atomics ? "yes" : "no");
      std::printf("    float atomics      %s\n", d.float_atomics ? "yes" : "no");
      std::printf("    shares host memory %s\n",
                  d.host_unified_memory ? "yes (the gsscale step stages without copies)" : "no");
    }
    const gss::DeviceChoice choice = gss::choose_device(device);
    std::printf("gsscale uses [%d] %s (%s)\n", choice.device.index, choice.device.label.c_str(),
                gss::app::in_flag_terms(choice.reason).c_str());
  });
}

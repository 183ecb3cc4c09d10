// The OpenCL devices of this machine, without opening any of them, and the one a Context would open.
// gsscale picks the first GPU if there is one, else the first CPU device; GSS_DEVICE or an app's --device
// flag (an index into list_device_info(), or a case-insensitive substring of "platform: device")
// overrides that.
//
//   for (const std::string& d : gss::list_devices()) ...      // "platform: device" labels
//   for (const gss::DeviceInfo& d : gss::list_device_info())   // label, type, memory, compute units, ...
//   gss::choose_device("").reason;                             // "first GPU", "GSS_DEVICE=1", ...
#pragma once
#include <CL/cl.h>

#include <cstdint>
#include <string>
#include <vector>

#include "gsscale/errors.h"
#include "gsscale/export.h"

namespace gss {

struct DeviceInfo {
  cl_platform_id platform = nullptr;
  cl_device_id id = nullptr;
  int index = 0;                 // position in list_device_info() (and gss::list_devices())
  std::string platform_name;
  std::string name;
  std::string label;             // "platform: device"
  cl_device_type type = 0;
  std::string type_name;         // "GPU", "CPU", "accelerator", ...
  std::string version;           // CL_DEVICE_VERSION
  std::string driver_version;
  std::string opencl_c_version;
  uint64_t global_mem_bytes = 0;
  uint64_t max_alloc_bytes = 0;
  uint64_t local_mem_bytes = 0;
  uint32_t compute_units = 0;
  size_t max_work_group_size = 0;
  uint32_t preferred_float_width = 1;
  bool fp64 = false;
  bool int64_atomics = false;
  bool float_atomics = false;    // cl_ext_float_atomics
  bool host_unified_memory = false;  // CL_DEVICE_HOST_UNIFIED_MEMORY: its buffers are host memory (CPU devices)
  std::string extensions;
};

// Every device of every platform, in platform then device order. Empty when no OpenCL driver is installed.
GSS_API std::vector<DeviceInfo> list_device_info();

struct DeviceChoice {
  DeviceInfo device;
  std::string reason;  // why this one: "first GPU", "GSS_DEVICE=1", ...
};

// spec: "" for the default rule (then GSS_DEVICE is consulted), otherwise an index or substring.
// Throws gss::Error when there is no device (with a hint to install pocl-opencl-icd) or when spec matches none.
GSS_API DeviceChoice choose_device(const std::string& spec = "");

// One "platform: device" entry per OpenCL device, in platform then device order; entry i is what the
// device spec "i" (gss::Context("i"), GSS_DEVICE=i, an app's --device i) selects. Empty when no OpenCL
// driver is installed (no exception).
GSS_API std::vector<std::string> list_devices();

}  // namespace gss

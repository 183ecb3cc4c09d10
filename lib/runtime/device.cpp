#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "core/env.h"
#include "gsscale/devices.h"
#include "gsscale/errors.h"
#include "runtime/cl_check.h"

namespace gss {
namespace {

std::string platform_string(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  GSS_CL_CHECK(clGetPlatformInfo(p, what, 0, nullptr, &n));
  std::string s(n, '\0');
  GSS_CL_CHECK(clGetPlatformInfo(p, what, n, s.data(), nullptr));
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string device_string(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  GSS_CL_CHECK(clGetDeviceInfo(d, what, 0, nullptr, &n));
  std::string s(n, '\0');
  GSS_CL_CHECK(clGetDeviceInfo(d, what, n, s.data(), nullptr));
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}

template <typename T>
T device_value(cl_device_id d, cl_device_info what) {
  T v{};
  GSS_CL_CHECK(clGetDeviceInfo(d, what, sizeof(T), &v, nullptr));
  return v;
}

std::string type_name(cl_device_type t) {
  if (t & CL_DEVICE_TYPE_GPU) return "GPU";
  if (t & CL_DEVICE_TYPE_CPU) return "CPU";
  if (t & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool has_extension(const std::string& list, const std::string& ext) {
  return (" " + list + " ").find(" " + ext + " ") != std::string::npos;
}

std::string device_list_text(const std::vector<DeviceInfo>& devices) {
  std::string s;
  for (const auto& d : devices) s += "\n  [" + std::to_string(d.index) + "] " + d.label + " (" + d.type_name + ")";
  return s;
}

}  // namespace

std::vector<DeviceInfo> list_device_info() {
  cl_uint n_platforms = 0;
  // The ICD loader returns CL_PLATFORM_NOT_FOUND_KHR when no driver is installed: that is "no devices".
  if (clGetPlatformIDs(0, nullptr, &n_platforms) != CL_SUCCESS || n_platforms == 0) return {};
  std::vector<cl_platform_id> platforms(n_platforms);
  GSS_CL_CHECK(clGetPlatformIDs(n_platforms, platforms.data(), nullptr));

  std::vector<DeviceInfo> out;
  for (cl_platform_id p : platforms) {
    cl_uint n_devices = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &n_devices) != CL_SUCCESS) continue;
    std::vector<cl_device_id> ids(n_devices);
    GSS_CL_CHECK(clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, n_devices, ids.data(), nullptr));
    const std::string pname = platform_string(p, CL_PLATFORM_NAME);
    for (cl_device_id id : ids) {
      DeviceInfo d;
      d.platform = p;
      d.id = id;
      d.index = static_cast<int>(out.size());
      d.platform_name = pname;
      d.name = device_string(id, CL_DEVICE_NAME);
      d.label = pname + ": " + d.name;
      d.type = device_value<cl_device_type>(id, CL_DEVICE_TYPE);
      d.type_name = type_name(d.type);
      d.version = device_string(id, CL_DEVICE_VERSION);
      d.driver_version = device_string(id, CL_DRIVER_VERSION);
      d.opencl_c_version = device_string(id, CL_DEVICE_OPENCL_C_VERSION);
      d.global_mem_bytes = device_value<cl_ulong>(id, CL_DEVICE_GLOBAL_MEM_SIZE);
      d.max_alloc_bytes = device_value<cl_ulong>(id, CL_DEVICE_MAX_MEM_ALLOC_SIZE);
      d.local_mem_bytes = device_value<cl_ulong>(id, CL_DEVICE_LOCAL_MEM_SIZE);
      d.compute_units = device_value<cl_uint>(id, CL_DEVICE_MAX_COMPUTE_UNITS);
      d.max_work_group_size = device_value<size_t>(id, CL_DEVICE_MAX_WORK_GROUP_SIZE);
      d.preferred_float_width = device_value<cl_uint>(id, CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT);
      d.extensions = device_string(id, CL_DEVICE_EXTENSIONS);
      d.fp64 = has_extension(d.extensions, "cl_khr_fp64") ||
               device_value<cl_device_fp_config>(id, CL_DEVICE_DOUBLE_FP_CONFIG) != 0;
      d.int64_atomics = has_extension(d.extensions, "cl_khr_int64_base_atomics");
      d.float_atomics = has_extension(d.extensions, "cl_ext_float_atomics");
      d.host_unified_memory = device_value<cl_bool>(id, CL_DEVICE_HOST_UNIFIED_MEMORY) == CL_TRUE;
      out.push_back(std::move(d));
    }
  }
  return out;
}

DeviceChoice choose_device(const std::string& spec_in) {
  const std::vector<DeviceInfo> devices = list_device_info();
  if (devices.empty())
    throw Error(
        "no OpenCL device found: install an OpenCL driver, e.g. `apt-get install pocl-opencl-icd` for the "
        "CPU, or your GPU vendor's OpenCL ICD");

  std::string spec = spec_in, source = "device_spec";
  if (spec.empty()) {
    if (std::string env = env_text("GSS_DEVICE"); !env.empty()) spec = std::move(env), source = "GSS_DEVICE";
  }
  if (!spec.empty()) {
    const bool numeric = std::all_of(spec.begin(), spec.end(), [](unsigned char c) { return std::isdigit(c); });
    if (numeric) {
      const size_t i = std::stoul(spec);
      if (i >= devices.size())
        throw Error(source + "=" + spec + ": no device with that index; devices are:" + device_list_text(devices));
      return {devices[i], source + "=" + spec};
    }
    for (const auto& d : devices)
      if (lower(d.label).find(lower(spec)) != std::string::npos) return {d, source + "=\"" + spec + "\" matches"};
    throw Error(source + "=\"" + spec + "\" matches no device; devices are:" + device_list_text(devices));
  }
  for (const auto& d : devices)
    if (d.type & CL_DEVICE_TYPE_GPU) return {d, "first GPU"};
  for (const auto& d : devices)
    if (d.type & CL_DEVICE_TYPE_CPU) return {d, "no GPU; first CPU device"};
  return {devices[0], "no GPU or CPU device; first device"};
}

}  // namespace gss

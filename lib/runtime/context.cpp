#include "runtime/context.h"

#include <cstdlib>

namespace gss {

Context::Context(const std::string& device_spec) {
  DeviceChoice choice = choose_device(device_spec);
  device_ = choice.device;
  reason_ = choice.reason;
  cl_int err = CL_SUCCESS;
  const cl_context_properties props[] = {CL_CONTEXT_PLATFORM,
                                         reinterpret_cast<cl_context_properties>(device_.platform), 0};
  cl_device_id dev = device_.id;
  context_ = ClContext(clCreateContext(props, 1, &dev, nullptr, nullptr, &err));
  GSS_CL_CHECK(err);
  // OpenCL 1.2 entry point: available on every driver, including ones that report 3.0 (PoCL).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-declarations"
  compute_ = ClQueue(clCreateCommandQueue(context_.get(), dev, 0, &err));
  GSS_CL_CHECK(err);
  transfer_ = ClQueue(clCreateCommandQueue(context_.get(), dev, 0, &err));
  GSS_CL_CHECK(err);
#pragma GCC diagnostic pop
  programs_ = std::make_unique<ProgramCache>(context_.get(), device_);
}

cl_kernel Context::kernel(const std::string& file, const std::string& name, const std::string& options) {
  const std::string key = file + "\n" + options + "\n" + name;
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second.get();
  cl_program program = programs_->get(file, options);
  cl_int err = CL_SUCCESS;
  ClKernel k(clCreateKernel(program, name.c_str(), &err));
  if (err != CL_SUCCESS)
    throw ClError("clCreateKernel(" + name + ") from " + file + " returned " + cl_error_name(err), err);
  cl_kernel raw = k.get();
  kernels_.emplace(key, std::move(k));
  return raw;
}

void Context::finish() const {
  GSS_CL_CHECK(clFinish(transfer_.get()));
  GSS_CL_CHECK(clFinish(compute_.get()));
}

void enqueue_kernel(cl_command_queue queue, cl_kernel kernel, const char* name, cl_uint dims,
                    const size_t* global, const size_t* local) {
  for (cl_uint d = 0; d < dims; ++d)
    if (global[d] == 0) return;  // nothing to do; OpenCL rejects empty ranges
  const cl_int err = clEnqueueNDRangeKernel(queue, kernel, dims, nullptr, global, local, 0, nullptr, nullptr);
  if (err != CL_SUCCESS)
    throw ClError(std::string("launching kernel ") + name + " failed: " + cl_error_name(err), err);
  static const bool sync = [] {
    const char* s = std::getenv("GSS_SYNC_LAUNCHES");
    return s && *s && *s != '0';
  }();
  if (sync) {
    const cl_int e = clFinish(queue);
    if (e != CL_SUCCESS) throw ClError(std::string("kernel ") + name + " failed: " + cl_error_name(e), e);
  }
}

}  // namespace gss

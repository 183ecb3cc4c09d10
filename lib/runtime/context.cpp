#include "runtime/context.h"

#include <cstdlib>
#include <string>

#include "core/env.h"
#include "gsscale/errors.h"
#include "runtime/timeline.h"

namespace gss {
namespace {

std::string precision_options(const KernelPrecision& p) {
  std::string o;
  if (p.fast_math) o += " -cl-fast-relaxed-math -DGSS_FAST_MATH=1";
  if (p.fp64) o += " -DGSS_FP64=1";
  return o;
}

}  // namespace

KernelPrecision kernel_precision_from_env() {
  KernelPrecision p;
  p.fast_math = env_flag("GSS_FAST_MATH");
  p.fp64 = env_flag("GSS_FP64");
  return p;
}

Context::Impl::Impl(const std::string& device_spec) {
  DeviceChoice choice = choose_device(device_spec);
  device = choice.device;
  reason = choice.reason;
  cl_int err = CL_SUCCESS;
  const cl_context_properties props[] = {CL_CONTEXT_PLATFORM,
                                         reinterpret_cast<cl_context_properties>(device.platform), 0};
  cl_device_id dev = device.id;
  context = ClContext(clCreateContext(props, 1, &dev, nullptr, nullptr, &err));
  GSS_CL_CHECK(err);
  // OpenCL 1.2 entry point: available on every driver, including ones that report 3.0 (PoCL).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-declarations"
  // Profiling on: the step timeline reads command times (a timestamp pair per command, negligible).
  compute = ClQueue(clCreateCommandQueue(context.get(), dev, CL_QUEUE_PROFILING_ENABLE, &err));
  GSS_CL_CHECK(err);
  transfer = ClQueue(clCreateCommandQueue(context.get(), dev, CL_QUEUE_PROFILING_ENABLE, &err));
  GSS_CL_CHECK(err);
#pragma GCC diagnostic pop
  buffers = std::make_unique<BufferPool>(ledger, compute.get(), transfer.get(), device.global_mem_bytes,
                                         env_flag("GSS_BUFFER_POOL", true));
  zero_copy = device.host_unified_memory && env_flag("GSS_ZERO_COPY", true);
  programs_ = std::make_unique<ProgramCache>(context.get(), device);
  set_precision(kernel_precision_from_env());
}

void Context::Impl::set_precision(const KernelPrecision& precision) {
  if (precision.fp64 && !device.fp64)
    throw Error("fp64 kernels (GSS_FP64) need cl_khr_fp64, which device " + device.label + " does not report");
  precision_ = precision;
}

cl_kernel Context::Impl::kernel(const std::string& file, const std::string& name, const std::string& options) {
  const std::string build_options = options + precision_options(precision_);
  const std::string key = file + "\n" + build_options + "\n" + name;
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second.get();
  cl_program program = programs_->get(file, build_options);
  cl_int err = CL_SUCCESS;
  ClKernel k(clCreateKernel(program, name.c_str(), &err));
  if (err != CL_SUCCESS)
    throw ClError("clCreateKernel(" + name + ") from " + file + " returned " + cl_error_name(err), err);
  cl_kernel raw = k.get();
  kernels_.emplace(key, std::move(k));
  return raw;
}

Context::Context(const std::string& device_spec) : impl_(std::make_unique<Impl>(device_spec)) {}
Context::~Context() = default;

const DeviceInfo& Context::device() const { return impl_->device; }
const std::string& Context::choice_reason() const { return impl_->reason; }
Ledger& Context::ledger() { return impl_->ledger; }
const Ledger& Context::ledger() const { return impl_->ledger; }
cl_context Context::cl() const { return impl_->context.get(); }
cl_command_queue Context::compute_queue() const { return impl_->compute.get(); }
cl_command_queue Context::transfer_queue() const { return impl_->transfer.get(); }

void Context::finish() const {
  GSS_CL_CHECK(clFinish(impl_->transfer.get()));
  GSS_CL_CHECK(clFinish(impl_->compute.get()));
}

void wait_on_compute(Context& ctx, std::vector<cl_event>& events) {
  if (events.empty()) return;
  const cl_int err = clEnqueueBarrierWithWaitList(ctx.compute_queue(), cl_uint(events.size()), events.data(), nullptr);
  for (cl_event e : events) clReleaseEvent(e);
  events.clear();
  GSS_CL_CHECK(err);
}

void enqueue_kernel(cl_command_queue queue, cl_kernel kernel, const char* name, cl_uint dims,
                    const size_t* global, const size_t* local) {
  for (cl_uint d = 0; d < dims; ++d)
    if (global[d] == 0) return;  // nothing to do; OpenCL rejects empty ranges
  Timeline* timeline = Timeline::active();
  cl_event event = nullptr;
  const cl_int err = clEnqueueNDRangeKernel(queue, kernel, dims, nullptr, global, local, 0, nullptr,
                                            timeline && timeline->recording() ? &event : nullptr);
  if (err != CL_SUCCESS)
    throw ClError(std::string("launching kernel ") + name + " failed: " + cl_error_name(err), err);
  if (event) timeline->device_event(event, Lane::device, name);
  static const bool sync = env_flag("GSS_SYNC_LAUNCHES");
  if (sync) {
    const cl_int e = clFinish(queue);
    if (e != CL_SUCCESS) throw ClError(std::string("kernel ") + name + " failed: " + cl_error_name(e), e);
  }
}

}  // namespace gss

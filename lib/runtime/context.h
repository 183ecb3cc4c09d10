// The library's side of gss::Context (gsscale/context.h): one device, a compute queue and a transfer queue
// (so copies can overlap kernels; events order them), the memory ledger, the program cache and the kernel
// table; the launch helpers every stage uses. Buffers and kernels made from it must not outlive it. One
// thread enqueues at a time.
#pragma once
#include <CL/cl.h>

#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "gsscale/context.h"
#include "runtime/buffer_pool.h"
#include "runtime/cl_check.h"
#include "runtime/cl_handle.h"
#include "runtime/program_cache.h"

namespace gss {

// Kernel arithmetic for accuracy studies (docs/numerics.md); both off by default. The flags become build
// options, so the program cache keeps each variant apart (in memory and on disk).
struct KernelPrecision {
  bool fast_math = false;  // -cl-fast-relaxed-math and native_exp/log/sqrt/recip in the render kernels
  bool fp64 = false;       // raster forward/backward arithmetic in double (needs cl_khr_fp64); buffers stay float
};

// GSS_FAST_MATH=1 / GSS_FP64=1 (unset or 0: off).
KernelPrecision kernel_precision_from_env();

// The library's side of a Context: everything a stage needs to launch its kernels.
struct Context::Impl {
  explicit Impl(const std::string& device_spec);

  // Applies to kernels fetched after the call (each variant is cached on its own). Starts from
  // kernel_precision_from_env(). Throws gss::Error for fp64 on a device without cl_khr_fp64.
  void set_precision(const KernelPrecision& precision);
  const KernelPrecision& precision() const { return precision_; }

  // Kernel `name` from cl/<file> built with `options` (e.g. "-DTILE=16") plus the precision's options;
  // cached per (file, options, precision, name).
  cl_kernel kernel(const std::string& file, const std::string& name, const std::string& options = "");
  ProgramCache& programs() { return *programs_; }

  DeviceInfo device;
  std::string reason;
  ClContext context;
  ClQueue compute, transfer;
  Ledger ledger;
  std::unique_ptr<BufferPool> buffers;  // released device buffers for reuse; goes before the queues
  // Device buffers may wrap host memory without a copy (Buffer::wrap_host): the device reports unified host
  // memory (a CPU device), and GSS_ZERO_COPY is not 0.
  bool zero_copy = false;

 private:
  std::unique_ptr<ProgramCache> programs_;
  KernelPrecision precision_;
  std::map<std::string, ClKernel> kernels_;
};

// Local-memory kernel argument of the given size.
struct LocalBytes {
  size_t bytes;
};

namespace detail {
inline void set_arg(cl_kernel k, cl_uint i, cl_mem m) { GSS_CL_CHECK(clSetKernelArg(k, i, sizeof(cl_mem), &m)); }
inline void set_arg(cl_kernel k, cl_uint i, LocalBytes l) { GSS_CL_CHECK(clSetKernelArg(k, i, l.bytes, nullptr)); }
template <typename T>
std::enable_if_t<std::is_arithmetic_v<T> || std::is_trivially_copyable_v<T>> set_arg(cl_kernel k, cl_uint i,
                                                                                     const T& v) {
  GSS_CL_CHECK(clSetKernelArg(k, i, sizeof(T), &v));
}
}  // namespace detail

template <typename... Args>
void set_kernel_args(cl_kernel k, const Args&... args) {
  cl_uint i = 0;
  (detail::set_arg(k, i++, args), ...);
}

inline size_t round_up(size_t n, size_t multiple) { return (n + multiple - 1) / multiple * multiple; }

// Enqueues a 1-3D launch; `name` names the stage in errors. local = nullptr lets the driver choose the
// work-group size for the device. With GSS_SYNC_LAUNCHES=1 every launch is
// followed by clFinish, so an asynchronous failure is reported at the launch that caused it.
// Commands enqueued on the compute queue after this wait for `events` (transfers on the other queue), and
// the events are released. The host does not block.
void wait_on_compute(Context& ctx, std::vector<cl_event>& events);

void enqueue_kernel(cl_command_queue queue, cl_kernel kernel, const char* name, cl_uint dims,
                    const size_t* global, const size_t* local);

}  // namespace gss

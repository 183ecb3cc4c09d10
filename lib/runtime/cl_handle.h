// Owning handles for OpenCL objects: move-only, released in the destructor (which never throws).
#pragma once
#include <CL/cl.h>

#include <utility>

namespace gss {

template <typename T, cl_int (*Release)(T), cl_int (*Retain)(T)>
class ClHandle {
 public:
  ClHandle() = default;
  explicit ClHandle(T h) : h_(h) {}  // takes ownership
  ClHandle(const ClHandle& o) : h_(o.h_) {
    if (h_) Retain(h_);
  }
  ClHandle(ClHandle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  ClHandle& operator=(ClHandle o) noexcept {
    std::swap(h_, o.h_);
    return *this;
  }
  ~ClHandle() {
    if (h_) Release(h_);
  }
  T get() const { return h_; }
  explicit operator bool() const { return h_ != nullptr; }

 private:
  T h_ = nullptr;
};

using ClContext = ClHandle<cl_context, clReleaseContext, clRetainContext>;
using ClQueue = ClHandle<cl_command_queue, clReleaseCommandQueue, clRetainCommandQueue>;
using ClProgram = ClHandle<cl_program, clReleaseProgram, clRetainProgram>;
using ClKernel = ClHandle<cl_kernel, clReleaseKernel, clRetainKernel>;
using ClMem = ClHandle<cl_mem, clReleaseMemObject, clRetainMemObject>;
using ClEvent = ClHandle<cl_event, clReleaseEvent, clRetainEvent>;

}  // namespace gss

// A typed-agnostic OpenCL buffer whose bytes are recorded in the context's ledger under a named owner.
// Device buffers of 64 KiB and more come from, and go back to, the context's buffer pool (buffer_pool.h).
// Residency::device buffers are plain device allocations; Residency::mapped_host buffers use
// CL_MEM_ALLOC_HOST_PTR and are read/written by the host through map()/unmap().
#pragma once
#include <CL/cl.h>

#include <cstdint>
#include <string>
#include <vector>

#include "gsscale/ledger.h"
#include "runtime/cl_handle.h"

namespace gss {

class Context;

class Buffer {
 public:
  Buffer() = default;
  // A zero-byte buffer holds no cl_mem (kernels see a null pointer) but is still valid.
  Buffer(Context& ctx, std::string owner, size_t bytes, Residency residency = Residency::device);
  Buffer(Buffer&& o) noexcept;
  Buffer& operator=(Buffer&& o) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer();

  // A device buffer over `bytes` of host memory at `host` (CL_MEM_USE_HOST_PTR: no copy where the device
  // shares host memory, Context::Impl::zero_copy), counted by the ledger as device bytes like any buffer
  // the kernels use, and never pooled. The memory holds the buffer's contents when wrapped and must outlive
  // it; the host leaves it alone while device commands use it, and reads what kernels wrote after
  // sync_host().
  static Buffer wrap_host(Context& ctx, std::string owner, void* host, size_t bytes);
  // Makes the device's writes to a wrap_host buffer visible in its host memory (a blocking map and unmap).
  void sync_host();

  cl_mem mem() const { return mem_.get(); }
  operator cl_mem() const { return mem_.get(); }
  size_t bytes() const { return bytes_; }
  Residency residency() const { return residency_; }
  const std::string& owner() const { return owner_; }

  // Blocking transfers on the compute queue (after everything enqueued before them).
  void write(const void* src, size_t bytes, size_t offset = 0);
  void read(void* dst, size_t bytes, size_t offset = 0) const;
  void fill_zero();
  // Every 32-bit word set to `pattern` (bytes must be a multiple of 4); enqueued on the compute queue.
  void fill_u32(uint32_t pattern);
  // Non-blocking write on the transfer queue; `src` must stay valid and unchanged until the returned event
  // (owned by the caller) completes. Kernels that read the bytes must wait for it (wait_on_compute).
  cl_event write_async(const void* src, size_t bytes, size_t offset = 0);

  template <typename T>
  void upload(const std::vector<T>& v) {
    write(v.data(), v.size() * sizeof(T));
  }
  template <typename T>
  std::vector<T> download(size_t count) const {
    std::vector<T> v(count);
    read(v.data(), count * sizeof(T));
    return v;
  }

  // Blocking map of the whole buffer for host access (mapped_host buffers are meant for this).
  void* map(cl_map_flags flags = CL_MAP_READ | CL_MAP_WRITE);
  void unmap(void* ptr);

 private:
  void release();

  Context* ctx_ = nullptr;
  ClMem mem_;
  size_t bytes_ = 0;
  Residency residency_ = Residency::device;
  std::string owner_;
  ClEvent reuse_ready_;  // from the buffer pool: what write_async waits for (null: nothing)
  size_t capacity_ = 0;  // of mem_: bytes_, or up to 1/8 more when the pool gave it
  bool wraps_host_ = false;  // wrap_host
};

// Allocates and uploads in one go.
template <typename T>
Buffer make_buffer(Context& ctx, const std::string& owner, const std::vector<T>& v) {
  Buffer b(ctx, owner, v.size() * sizeof(T));
  if (!v.empty()) b.upload(v);
  return b;
}

}  // namespace gss

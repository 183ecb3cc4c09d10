#include "runtime/buffer.h"

#include "runtime/timeline.h"

#include <utility>

#include "runtime/cl_check.h"
#include "runtime/context.h"

namespace gss {

namespace {

void check_one_allocation(const Context& ctx, const std::string& owner, size_t bytes) {
  if (bytes > ctx.device().max_alloc_bytes)
    throw OutOfDeviceMemory("\"" + owner + "\" requests " + format_bytes(bytes) +
                            " in one buffer, more than the device's largest allocation (" +
                            format_bytes(ctx.device().max_alloc_bytes) + ")");
}

// After clCreateBuffer failed for `bytes` the ledger had granted: gives them back and throws.
[[noreturn]] void allocation_failed(Context& ctx, cl_int err, Residency residency, const std::string& owner,
                                    size_t bytes) {
  ctx.ledger().release(residency, owner, bytes);
  if (err == CL_MEM_OBJECT_ALLOCATION_FAILURE || err == CL_OUT_OF_RESOURCES || err == CL_OUT_OF_HOST_MEMORY)
    throw OutOfDeviceMemory("the OpenCL driver could not allocate " + format_bytes(bytes) + " for \"" + owner + "\" (" +
                            cl_error_name(err) + ") with " + format_bytes(ctx.ledger().current(Residency::device)) +
                            " of device memory in use");
  throw_cl_error(err, "clCreateBuffer", __FILE__, __LINE__);
}

}  // namespace

Buffer::Buffer(Context& ctx, std::string owner, size_t bytes, Residency residency)
    : ctx_(&ctx), bytes_(bytes), residency_(residency), owner_(std::move(owner)) {
  if (bytes_ == 0) return;
  check_one_allocation(ctx, owner_, bytes_);
  const cl_mem_flags flags = CL_MEM_READ_WRITE | (residency_ == Residency::mapped_host ? CL_MEM_ALLOC_HOST_PTR : 0);
  BufferPool& pool = *ctx.impl().buffers;
  const bool pooled = pool.pools(residency_, bytes_);
  if (pooled) {
    BufferPool::Reused reused = pool.take(flags, bytes_);
    mem_ = std::move(reused.mem);
    reuse_ready_ = std::move(reused.ready);
    capacity_ = reused.capacity;
    if (!mem_) pool.make_room(bytes_);
  }
  try {
    ctx.ledger().allocate(residency_, owner_, bytes_);
  } catch (const OutOfDeviceMemory&) {
    if (mem_) pool.give(flags, capacity_, bytes_, std::move(mem_));  // its markers come after reuse_ready_
    throw;
  }
  if (mem_) return;
  capacity_ = bytes_;
  cl_int err = CL_SUCCESS;
  mem_ = ClMem(clCreateBuffer(ctx.cl(), flags, bytes_, nullptr, &err));
  if (err != CL_SUCCESS && pooled) {  // the driver's memory may be held by idle buffers: free them, try again
    pool.clear();
    mem_ = ClMem(clCreateBuffer(ctx.cl(), flags, bytes_, nullptr, &err));
  }
  if (err != CL_SUCCESS) allocation_failed(ctx, err, residency_, owner_, bytes_);
}

Buffer Buffer::wrap_host(Context& ctx, std::string owner, void* host, size_t bytes) {
  Buffer b;
  b.ctx_ = &ctx;
  b.bytes_ = bytes;
  b.owner_ = std::move(owner);
  b.wraps_host_ = true;
  if (bytes == 0) return b;
  check_one_allocation(ctx, b.owner_, bytes);
  ctx.ledger().allocate(Residency::device, b.owner_, bytes);
  cl_int err = CL_SUCCESS;
  b.mem_ = ClMem(clCreateBuffer(ctx.cl(), CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, bytes, host, &err));
  if (err != CL_SUCCESS) allocation_failed(ctx, err, Residency::device, b.owner_, bytes);
  b.capacity_ = bytes;
  return b;
}

void Buffer::sync_host() {
  unmap(map(CL_MAP_READ));
}

Buffer::Buffer(Buffer&& o) noexcept
    : ctx_(std::exchange(o.ctx_, nullptr)),
      mem_(std::move(o.mem_)),
      bytes_(std::exchange(o.bytes_, 0)),
      residency_(o.residency_),
      owner_(std::move(o.owner_)),
      reuse_ready_(std::move(o.reuse_ready_)),
      capacity_(std::exchange(o.capacity_, 0)),
      wraps_host_(std::exchange(o.wraps_host_, false)) {}

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    release();
    ctx_ = std::exchange(o.ctx_, nullptr);
    mem_ = std::move(o.mem_);
    bytes_ = std::exchange(o.bytes_, 0);
    residency_ = o.residency_;
    owner_ = std::move(o.owner_);
    reuse_ready_ = std::move(o.reuse_ready_);
    capacity_ = std::exchange(o.capacity_, 0);
    wraps_host_ = std::exchange(o.wraps_host_, false);
  }
  return *this;
}

namespace {

// A transfer's event for the step timeline when one is recording: slot() is null otherwise.
class TimelineEvent {
 public:
  TimelineEvent(const char* what, const std::string& owner) : timeline_(Timeline::active()), what_(what), owner_(owner) {
    if (timeline_ && !timeline_->recording()) timeline_ = nullptr;
  }
  ~TimelineEvent() {
    if (event_) timeline_->device_event(event_, Lane::transfer, std::string(what_) + " " + owner_);
  }
  cl_event* slot() { return timeline_ ? &event_ : nullptr; }

 private:
  Timeline* timeline_;
  const char* what_;
  const std::string& owner_;
  cl_event event_ = nullptr;
};

}  // namespace

Buffer::~Buffer() { release(); }

void Buffer::release() {
  if (ctx_ && mem_) {
    ctx_->ledger().release(residency_, owner_, bytes_);
    BufferPool& pool = *ctx_->impl().buffers;
    if (BufferPool::pooled_kind(residency_, bytes_) && !wraps_host_)
      pool.give(CL_MEM_READ_WRITE, capacity_, bytes_, std::move(mem_));
  }
  mem_ = ClMem();
  reuse_ready_ = ClEvent();
  bytes_ = 0;
  wraps_host_ = false;
}

void Buffer::write(const void* src, size_t bytes, size_t offset) {
  if (bytes == 0) return;
  if (offset + bytes > bytes_) throw Error("write of " + std::to_string(bytes) + " bytes past the end of " + owner_);
  TimelineEvent event("upload", owner_);
  GSS_CL_CHECK(clEnqueueWriteBuffer(ctx_->compute_queue(), mem_.get(), CL_TRUE, offset, bytes, src, 0, nullptr,
                                    event.slot()));
}

cl_event Buffer::write_async(const void* src, size_t bytes, size_t offset) {
  if (offset + bytes > bytes_) throw Error("write of " + std::to_string(bytes) + " bytes past the end of " + owner_);
  cl_event event = nullptr;
  const cl_event ready = reuse_ready_.get();  // a reused buffer's earlier user's compute commands
  GSS_CL_CHECK(clEnqueueWriteBuffer(ctx_->transfer_queue(), mem_.get(), CL_FALSE, offset, bytes, src, ready ? 1 : 0,
                                    ready ? &ready : nullptr, &event));
  if (Timeline* t = Timeline::active(); t && t->recording()) {
    clRetainEvent(event);
    t->device_event(event, Lane::transfer, "upload " + owner_);
  }
  return event;
}

void Buffer::read(void* dst, size_t bytes, size_t offset) const {
  if (bytes == 0) return;
  if (offset + bytes > bytes_) throw Error("read of " + std::to_string(bytes) + " bytes past the end of " + owner_);
  TimelineEvent event("download", owner_);
  GSS_CL_CHECK(
      clEnqueueReadBuffer(ctx_->compute_queue(), mem_.get(), CL_TRUE, offset, bytes, dst, 0, nullptr, event.slot()));
}

void Buffer::fill_zero() {
  if (bytes_ == 0) return;
  const cl_uchar zero = 0;
  TimelineEvent event("zero", owner_);
  GSS_CL_CHECK(clEnqueueFillBuffer(ctx_->compute_queue(), mem_.get(), &zero, 1, 0, bytes_, 0, nullptr, event.slot()));
}

void Buffer::fill_u32(uint32_t pattern) {
  if (bytes_ == 0) return;
  TimelineEvent event("fill", owner_);
  GSS_CL_CHECK(clEnqueueFillBuffer(ctx_->compute_queue(), mem_.get(), &pattern, sizeof(pattern), 0, bytes_, 0, nullptr,
                                   event.slot()));
}

void* Buffer::map(cl_map_flags flags) {
  if (bytes_ == 0) return nullptr;
  cl_int err = CL_SUCCESS;
  void* p = clEnqueueMapBuffer(ctx_->compute_queue(), mem_.get(), CL_TRUE, flags, 0, bytes_, 0, nullptr, nullptr,
                               &err);
  GSS_CL_CHECK(err);
  return p;
}

void Buffer::unmap(void* ptr) {
  if (!ptr) return;
  GSS_CL_CHECK(clEnqueueUnmapMemObject(ctx_->compute_queue(), mem_.get(), ptr, 0, nullptr, nullptr));
  GSS_CL_CHECK(clFinish(ctx_->compute_queue()));
}

}  // namespace gss

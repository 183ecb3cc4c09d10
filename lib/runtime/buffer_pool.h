// Released device buffers kept for reuse. On a CPU device a buffer is a host allocation, and the C
// allocator gives large ones back to the OS when they are freed, so every step's buffers page-fault (and
// the kernel clears each page) afresh: 50k faults a step at 1M Gaussians in the device-resident mode
// (docs/benchmarks.md). A GPU driver's clCreateBuffer is not free either.
//
// The pool keeps a released cl_mem and gives it at once to a later request of its size or up to 1/8 less
// (sizes that follow the visible count change from step to step; the slack counts as pooled). Markers
// enqueued on both queues at the release keep the users apart: the compute queue is in order, and waits for
// the old user's transfers where they are not done; the new user's transfers wait for the old user's
// compute commands (Buffer::write_async). So a reused buffer is never written while an earlier command
// still reads it, nor read before an earlier write is done. Contents are whatever the last user left, as a
// fresh buffer's are undefined. Idle buffers are memory held: the ledger reports them apart from the bytes
// in use (Ledger::pooled, peak_reserved), and a fresh allocation first drops idle buffers until they are at
// most a quarter of the peak in use and the whole fits the device budget and the device's memory.
// GSS_BUFFER_POOL=0 turns it off, and so does the gsscale offload mode while it trains (set_enabled). Buffers of the
// device residency and of at least kMinPooledBytes only: smaller ones come from the allocator's bins without faults.
#pragma once
#include <CL/cl.h>

#include <cstdint>
#include <list>
#include <mutex>

#include "gsscale/ledger.h"
#include "runtime/cl_handle.h"

namespace gss {

class BufferPool {
 public:
  static constexpr size_t kMinPooledBytes = size_t(64) << 10;

  BufferPool(Ledger& ledger, cl_command_queue compute, cl_command_queue transfer, uint64_t device_bytes, bool enabled);
  BufferPool(const BufferPool&) = delete;
  BufferPool& operator=(const BufferPool&) = delete;
  ~BufferPool() { clear(); }

  // Whether a buffer of this residency and size goes back to the pool when released (give), and whether a
  // request for one may be served from it (pools: only while enabled).
  static bool pooled_kind(Residency r, size_t bytes) { return r == Residency::device && bytes >= kMinPooledBytes; }
  bool pools(Residency r, size_t bytes) const { return enabled_ && pooled_kind(r, bytes); }
  // Off: the idle buffers are released, and released buffers are no longer kept. From the thread that
  // enqueues, between steps.
  void set_enabled(bool on) {
    enabled_ = on;
    if (!on) clear();
  }
  bool enabled() const { return enabled_; }
  struct Reused {
    ClMem mem;      // null: none idle of this size
    ClEvent ready;  // the old user's compute commands (null: done); the new user's transfers wait for it
    size_t capacity = 0;  // of mem: bytes <= capacity, capacity - bytes <= capacity / 8
  };
  // The smallest idle buffer with `flags` that holds `bytes` and is at most 1/8 larger than they need.
  Reused take(cl_mem_flags flags, size_t bytes);
  // Keeps a released buffer (pooled_kind must hold); releases it instead while the pool is off or where the
  // driver refuses the markers. Called from destructors, so it does not throw.
  // `capacity` as take() returned it (or the size of a fresh buffer), `used` as requested.
  void give(cl_mem_flags flags, size_t capacity, size_t used, ClMem mem) noexcept;
  // Before a fresh allocation of `bytes`: drops idle buffers until they are at most a quarter of the device
  // peak in use, and in use plus idle fit the ledger's budget and the device's memory.
  void make_room(size_t bytes);
  void clear();

 private:
  struct Idle {
    cl_mem_flags flags;
    size_t bytes;
    ClMem mem;
    ClEvent compute_done, transfer_done;  // markers enqueued at the release
  };
  void drop(std::list<Idle>::iterator it);  // mutex_ held

  Ledger& ledger_;
  cl_command_queue compute_, transfer_;
  uint64_t device_bytes_;
  bool enabled_;
  std::mutex mutex_;
  std::list<Idle> idle_;  // oldest first
  uint64_t idle_bytes_ = 0;
  uint64_t slack_bytes_ = 0;  // capacity - used of the reused buffers in use
};

}  // namespace gss

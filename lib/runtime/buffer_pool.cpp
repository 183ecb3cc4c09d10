#include "runtime/buffer_pool.h"

#include <algorithm>

#include "runtime/cl_check.h"

namespace gss {
namespace {

bool complete(const ClEvent& e) {
  cl_int status = CL_QUEUED;
  GSS_CL_CHECK(clGetEventInfo(e.get(), CL_EVENT_COMMAND_EXECUTION_STATUS, sizeof(status), &status, nullptr));
  return status == CL_COMPLETE;  // a negative status (a failed command) keeps the buffer out of reuse
}

// Null when the driver refuses the marker (the buffer is then released, not kept).
ClEvent marker(cl_command_queue q) {
  cl_event e = nullptr;
  if (clEnqueueMarkerWithWaitList(q, 0, nullptr, &e) != CL_SUCCESS) return ClEvent();
  return ClEvent(e);
}

}  // namespace

BufferPool::BufferPool(Ledger& ledger, cl_command_queue compute, cl_command_queue transfer, uint64_t device_bytes,
                       bool enabled)
    : ledger_(ledger), compute_(compute), transfer_(transfer), device_bytes_(device_bytes), enabled_(enabled) {}

BufferPool::Reused BufferPool::take(cl_mem_flags flags, size_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto best = idle_.end();
  for (auto it = idle_.begin(); it != idle_.end(); ++it)
    if (it->flags == flags && it->bytes >= bytes && it->bytes - bytes <= it->bytes / 8 &&
        (best == idle_.end() || it->bytes < best->bytes))
      best = it;
  if (best == idle_.end()) return Reused{};
  // The compute queue is in order, so the new user's compute commands run after the old user's; they also
  // wait for the old user's transfers. Its own transfers wait for the old compute commands (Reused::ready).
  if (!complete(best->transfer_done)) {
    const cl_event wait = best->transfer_done.get();
    GSS_CL_CHECK(clEnqueueBarrierWithWaitList(compute_, 1, &wait, nullptr));
  }
  Reused out{std::move(best->mem), complete(best->compute_done) ? ClEvent() : std::move(best->compute_done),
             best->bytes};
  slack_bytes_ += out.capacity - bytes;
  drop(best);
  return out;
}

void BufferPool::give(cl_mem_flags flags, size_t capacity, size_t used, ClMem mem) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  slack_bytes_ -= capacity - used;  // a buffer taken with slack may come back after the pool was turned off
  if (enabled_) {
    Idle idle{flags, capacity, std::move(mem), marker(compute_), marker(transfer_)};
    if (idle.compute_done && idle.transfer_done) {
      idle_.push_back(std::move(idle));
      idle_bytes_ += capacity;
    }
  }
  ledger_.set_pooled(Residency::device, idle_bytes_ + slack_bytes_);
}

void BufferPool::make_room(size_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (idle_.empty()) return;
  const uint64_t in_use = ledger_.current(Residency::device) + bytes;
  uint64_t limit = in_use + std::max(ledger_.peak(Residency::device), in_use) / 4;
  if (const uint64_t budget = ledger_.device_budget(); budget > 0) limit = std::min(limit, budget);
  limit = std::min(limit, device_bytes_);
  // Best fit: the smallest idle buffer that makes the room alone (else the largest, and again), so a
  // small request does not cost a large buffer that the next step would fault in afresh.
  while (!idle_.empty() && in_use + idle_bytes_ > limit) {
    const uint64_t short_by = in_use + idle_bytes_ - limit;
    auto victim = idle_.begin();
    for (auto it = idle_.begin(); it != idle_.end(); ++it) {
      const bool fits = it->bytes >= short_by, victim_fits = victim->bytes >= short_by;
      if (fits ? !victim_fits || it->bytes < victim->bytes : !victim_fits && it->bytes > victim->bytes) victim = it;
    }
    drop(victim);
  }
}

void BufferPool::clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  while (!idle_.empty()) drop(idle_.begin());
}

void BufferPool::drop(std::list<Idle>::iterator it) {
  idle_bytes_ -= it->bytes;
  idle_.erase(it);
  ledger_.set_pooled(Residency::device, idle_bytes_ + slack_bytes_);
}

}  // namespace gss

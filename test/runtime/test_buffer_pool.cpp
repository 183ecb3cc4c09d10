// The context's buffer pool (lib/runtime/buffer_pool.h): exact-size reuse, ordering against commands still
// queued for the buffer's earlier user, and the bounds on what it holds idle.
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <thread>
#include <vector>

#include "runtime/buffer.h"
#include "runtime/cl_check.h"
#include "runtime/context.h"

using namespace gss;

namespace {

constexpr size_t MiB = size_t(1) << 20;

// A user event that holds back every command made to wait for it, until open().
struct Gate {
  explicit Gate(Context& ctx) {
    cl_int err = CL_SUCCESS;
    event = clCreateUserEvent(ctx.cl(), &err);
    GSS_CL_CHECK(err);
  }
  ~Gate() {
    open();
    clReleaseEvent(event);
  }
  void open() {
    if (!opened) clSetUserEventStatus(event, CL_COMPLETE);
    opened = true;
  }
  cl_event event = nullptr;
  bool opened = false;
};

// A buffer released while a write to it on `queue` waits for the gate, and the buffer the pool gives next:
// the same cl_mem.
Buffer reused_during_gated_write(Context& ctx, cl_command_queue queue, const Gate& gate,
                                 const std::vector<int>& old_bytes) {
  Buffer a(ctx, "a", MiB);
  GSS_CL_CHECK(clEnqueueWriteBuffer(queue, a.mem(), CL_FALSE, 0, MiB, old_bytes.data(), 1, &gate.event, nullptr));
  const cl_mem reused = a.mem();
  a = Buffer();
  Buffer b(ctx, "b", MiB);
  REQUIRE(b.mem() == reused);
  return b;
}

}  // namespace

TEST_CASE("released device buffers are reused at their size and held apart from the bytes in use", "[runtime]") {
  Context ctx;
  Ledger& ledger = ctx.ledger();
  cl_mem first = nullptr;
  {
    Buffer a(ctx, "a", MiB);
    first = a.mem();
  }
  CHECK(ledger.current(Residency::device) == 0);
  CHECK(ledger.pooled(Residency::device) == MiB);
  CHECK(ledger.peak(Residency::device) == MiB);
  CHECK(ledger.peak_reserved(Residency::device) == MiB);
  Buffer ballast(ctx, "ballast", 16 * MiB);  // a peak in use that lets the pool keep what follows idle

  Buffer b(ctx, "b", MiB);
  CHECK(b.mem() == first);
  CHECK(ledger.pooled(Residency::device) == 0);
  CHECK(ledger.current(Residency::device) == 17 * MiB);
  const std::vector<int> v(MiB / sizeof(int), 7);
  b.upload(v);
  CHECK(b.download<int>(v.size()) == v);

  Buffer c(ctx, "c", MiB + 4);  // larger: a fresh buffer
  CHECK(c.mem() != first);
  b = Buffer();
  {
    Buffer smaller(ctx, "smaller", MiB - MiB / 8);  // within 1/8: the idle buffer, its slack counted as pooled
    CHECK(smaller.mem() == first);
    CHECK(ledger.pooled(Residency::device) == MiB / 8);
    CHECK(ledger.current(Residency::device) == 17 * MiB + 4 + MiB - MiB / 8);
  }
  CHECK(ledger.pooled(Residency::device) == MiB);
  Buffer much_smaller(ctx, "much smaller", MiB / 2);  // past 1/8: fresh
  CHECK(much_smaller.mem() != first);
  CHECK(ledger.pooled(Residency::device) == MiB);
  much_smaller = Buffer();
  b = Buffer(ctx, "b", MiB);
  CHECK(b.mem() == first);
  { Buffer small(ctx, "small", BufferPool::kMinPooledBytes - 4); }  // below the pool's floor: released
  { Buffer host(ctx, "host", MiB, Residency::mapped_host); }        // mapped host arrays are not pooled
  CHECK(ledger.pooled(Residency::device) == MiB / 2);               // much_smaller's
  CHECK(ledger.pooled(Residency::mapped_host) == 0);
}

TEST_CASE("a pool turned off releases its idle buffers and forgets the slack of those it gave", "[runtime]") {
  Context ctx;
  BufferPool& pool = *ctx.impl().buffers;
  Buffer ballast(ctx, "ballast", 16 * MiB);
  { Buffer a(ctx, "a", MiB); }
  Buffer b(ctx, "b", MiB - 4);  // a's buffer, 4 bytes of slack
  { Buffer c(ctx, "c", 2 * MiB); }
  CHECK(ctx.ledger().pooled(Residency::device) == 2 * MiB + 4);
  pool.set_enabled(false);
  CHECK(ctx.ledger().pooled(Residency::device) == 4);
  b = Buffer();
  CHECK(ctx.ledger().pooled(Residency::device) == 0);
  { Buffer d(ctx, "d", MiB); }
  CHECK(ctx.ledger().pooled(Residency::device) == 0);
  pool.set_enabled(true);
  { Buffer e(ctx, "e", MiB); }
  CHECK(ctx.ledger().pooled(Residency::device) == MiB);
}

TEST_CASE("GSS_BUFFER_POOL=0 releases every buffer", "[runtime]") {
  setenv("GSS_BUFFER_POOL", "0", 1);
  Context ctx;
  unsetenv("GSS_BUFFER_POOL");
  { Buffer a(ctx, "a", MiB); }
  CHECK(ctx.ledger().pooled(Residency::device) == 0);
  CHECK(ctx.ledger().peak_reserved(Residency::device) == MiB);
}

// PoCL orders commands on one buffer across queues by itself, so the contents come out right here even
// without the pool's ordering; the status checks below see the ordering itself.
TEST_CASE("a reused buffer's commands run after those of its earlier user, on either queue", "[runtime]") {
  Context ctx;
  const size_t n = MiB / sizeof(int);
  const std::vector<int> old_bytes(n, 1), new_bytes(n, 2);
  const auto done = [](cl_event e) {
    cl_int status = CL_QUEUED;
    GSS_CL_CHECK(clGetEventInfo(e, CL_EVENT_COMMAND_EXECUTION_STATUS, sizeof(status), &status, nullptr));
    return status == CL_COMPLETE;
  };
  const auto settle = [&] {  // time for a command that could run to run
    GSS_CL_CHECK(clFlush(ctx.compute_queue()));
    GSS_CL_CHECK(clFlush(ctx.transfer_queue()));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  };

  SECTION("the new user's transfer waits for the old user's compute command") {
    Gate gate(ctx);
    Buffer b = reused_during_gated_write(ctx, ctx.compute_queue(), gate, old_bytes);
    cl_event write = b.write_async(new_bytes.data(), MiB);
    settle();
    CHECK_FALSE(done(write));
    gate.open();
    GSS_CL_CHECK(clWaitForEvents(1, &write));
    clReleaseEvent(write);
    GSS_CL_CHECK(clFinish(ctx.compute_queue()));
    CHECK(b.download<int>(n) == new_bytes);
  }

  SECTION("the new user's compute commands wait for the old user's transfer") {
    Gate gate(ctx);
    Buffer b = reused_during_gated_write(ctx, ctx.transfer_queue(), gate, old_bytes);
    cl_event write = nullptr;
    GSS_CL_CHECK(
        clEnqueueWriteBuffer(ctx.compute_queue(), b.mem(), CL_FALSE, 0, MiB, new_bytes.data(), 0, nullptr, &write));
    cl_event after = nullptr;  // touches no buffer: only the queue's order holds it back
    GSS_CL_CHECK(clEnqueueMarkerWithWaitList(ctx.compute_queue(), 0, nullptr, &after));
    settle();
    CHECK_FALSE(done(after));
    gate.open();
    GSS_CL_CHECK(clFinish(ctx.transfer_queue()));
    GSS_CL_CHECK(clFinish(ctx.compute_queue()));
    clReleaseEvent(write);
    clReleaseEvent(after);
    CHECK(b.download<int>(n) == new_bytes);
  }
}

TEST_CASE("idle buffers are dropped before a fresh allocation: a quarter of the peak in use, and the budget",
          "[runtime]") {
  Context ctx;
  Ledger& ledger = ctx.ledger();
  const size_t KiB = 1024;
  { Buffer big(ctx, "big", 8 * MiB); }
  CHECK(ledger.pooled(Residency::device) == 8 * MiB);
  Buffer one(ctx, "one", MiB);  // 1 in use + 8 idle > 1 + 8 / 4
  CHECK(ledger.pooled(Residency::device) == 0);
  ledger.reset_peaks();

  Buffer a(ctx, "a", 4 * MiB);
  { Buffer b(ctx, "b", 1536 * KiB); }  // the peak in use is now 6.5 MiB
  CHECK(ledger.pooled(Residency::device) == 1536 * KiB);
  Buffer c(ctx, "c", 512 * KiB);  // 5.5 in use + 1.5 idle <= 5.5 + 6.5 / 4: kept
  CHECK(ledger.pooled(Residency::device) == 1536 * KiB);
  CHECK(ledger.peak(Residency::device) == 6656 * KiB);
  CHECK(ledger.peak_reserved(Residency::device) == 7 * MiB);

  ledger.set_device_budget(7 * MiB);
  Buffer d(ctx, "d", MiB);  // 6.5 in use + 1.5 idle would pass the budget: dropped
  CHECK(ledger.pooled(Residency::device) == 0);
  CHECK(ledger.current(Residency::device) == 6656 * KiB);
  // An idle buffer never refuses a request within the budget: it makes way.
  { Buffer e(ctx, "e", 256 * KiB); }
  CHECK(ledger.pooled(Residency::device) == 256 * KiB);
  Buffer f(ctx, "f", 512 * KiB);
  CHECK(ledger.pooled(Residency::device) == 0);
  CHECK(ledger.current(Residency::device) == 7 * MiB);
  CHECK_THROWS_AS(Buffer(ctx, "g", MiB), OutOfDeviceMemory);
}

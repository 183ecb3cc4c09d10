// gss::Context: the handle of one OpenCL device (its context, a compute and a transfer queue, the memory
// ledger and the compiled-kernel cache). Everything made with a Context (DeviceScene, Trainer) must not
// outlive it.
//
//   gss::Context ctx;        // default device: the first GPU, else the first CPU device; GSS_DEVICE overrides
//   gss::Context ctx("1");   // entry 1 of gss::list_devices(), or a case-insensitive substring of it
//   ctx.device().label;      // "platform: device"
//   ctx.ledger().peak(gss::Residency::device);  // peak device bytes
#pragma once
#include <CL/cl.h>

#include <memory>
#include <string>

#include "gsscale/devices.h"
#include "gsscale/errors.h"
#include "gsscale/export.h"
#include "gsscale/ledger.h"

namespace gss {

class GSS_API Context {
 public:
  // device_spec: "" (default rule, then GSS_DEVICE), an index or a substring of "platform: device".
  // Throws gss::Error when no device matches, gss::ClError when the driver fails.
  explicit Context(const std::string& device_spec = "");
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceInfo& device() const;
  const std::string& choice_reason() const;  // why this device: "first GPU", "GSS_DEVICE=1", ...
  Ledger& ledger();
  const Ledger& ledger() const;

  // Waits for all enqueued work on both queues.
  void finish() const;

  // OpenCL interop: the handles gsscale enqueues on, owned by the Context (do not release them). Work a
  // caller enqueues on them runs in order with gsscale's own on that queue.
  cl_context cl() const;
  cl_command_queue compute_queue() const;
  cl_command_queue transfer_queue() const;

  // The library's side (kernel table, program cache, kernel precision), defined in the library only.
  struct Impl;
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace gss

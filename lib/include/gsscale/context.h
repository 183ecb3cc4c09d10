// gss::Context: the handle of one OpenCL device (its context, a compute and a transfer queue, the memory
// ledger and the compiled-kernel cache). Everything made with a Context (DeviceScene, Trainer, Buffer)
// must not outlive it.
//
//   gss::Context ctx;        // default device: the first GPU, else the first CPU device; GSS_DEVICE overrides
//   gss::Context ctx("1");   // entry 1 of gss::list_devices(), or a case-insensitive substring of it
//   ctx.device().label;      // "platform: device"
//   ctx.ledger().peak(gss::Residency::device);  // peak device bytes
#pragma once
#include "gsscale/errors.h"
#include "runtime/context.h"
#include "runtime/ledger.h"

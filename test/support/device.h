// One OpenCL context per test binary (kernels compile once), on the device gsscale would choose.
#pragma once
#include "runtime/context.h"

namespace gss::test {

inline Context& context() {
  static Context ctx;
  return ctx;
}

}  // namespace gss::test

// The OpenCL devices of this machine, without opening any of them.
#pragma once
#include <string>
#include <vector>

#include "gsscale/export.h"

namespace gss {

// One "platform: device" entry per OpenCL device, in platform then device order; entry i is what the
// device spec "i" (gss::Context("i"), GSS_DEVICE=i, an app's --device i) selects. Empty when no OpenCL
// driver is installed (no exception).
GSS_API std::vector<std::string> list_devices();

}  // namespace gss

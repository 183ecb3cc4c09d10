// The OpenCL devices of this machine, without opening any of them, and the one a Context would open.
//
//   for (const std::string& d : gss::list_devices()) ...      // "platform: device" labels
//   for (const gss::DeviceInfo& d : gss::list_device_info())   // label, type, memory, compute units, ...
//   gss::choose_device("").reason;                             // "first GPU", "GSS_DEVICE=1", ...
#pragma once
#include <string>
#include <vector>

#include "gsscale/errors.h"
#include "gsscale/export.h"
#include "runtime/device.h"

namespace gss {

// One "platform: device" entry per OpenCL device, in platform then device order; entry i is what the
// device spec "i" (gss::Context("i"), GSS_DEVICE=i, an app's --device i) selects. Empty when no OpenCL
// driver is installed (no exception).
GSS_API std::vector<std::string> list_devices();

}  // namespace gss

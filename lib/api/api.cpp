// The small entry points of the public API that have no home in the internal layers.
#include <string>
#include <vector>

#include "gsscale/devices.h"
#include "gsscale/version.h"
#include "runtime/device.h"

namespace gss {

std::string version() { return GSS_VERSION_STRING; }

std::vector<std::string> list_devices() {
  std::vector<std::string> labels;
  for (const DeviceInfo& d : list_device_info()) labels.push_back(d.label);
  return labels;
}

}  // namespace gss

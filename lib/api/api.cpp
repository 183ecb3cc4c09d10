// The small entry points of the public API that have no home in the internal layers.
#include <string>
#include <vector>

#include "core/colmap.h"
#include "gsscale/dataset.h"
#include "gsscale/devices.h"
#include "gsscale/version.h"
#include "gsscale/devices.h"

namespace gss {

std::string version() { return GSS_VERSION_STRING; }

std::vector<std::string> list_devices() {
  std::vector<std::string> labels;
  for (const DeviceInfo& d : list_device_info()) labels.push_back(d.label);
  return labels;
}

Camera colmap_camera(const std::string& dir, const std::string& image_name) {
  const ColmapModel model = read_colmap_model(dir);
  for (const ColmapImage& image : model.images)
    if (image.name == image_name) return pinhole_camera(model, image);
  std::string known;
  for (size_t i = 0; i < model.images.size() && i < 5; ++i) known += (i ? ", " : "") + model.images[i].name;
  throw InputError("COLMAP model " + model.source_dir + " has no image named \"" + image_name + "\" (it has " +
                   std::to_string(model.images.size()) + " images: " + known + (model.images.size() > 5 ? ", ..." : "") +
                   ")");
}

}  // namespace gss

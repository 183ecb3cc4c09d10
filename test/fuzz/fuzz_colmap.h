// The checks both COLMAP fuzz targets apply to a model the reader accepted.
#pragma once
#include <set>

#include "core/colmap.h"
#include "fuzz_common.h"

namespace gss::fuzz {

inline void check_model(const ColmapModel& m) {
  if (m.cameras.empty() || m.images.empty()) finding("accepted a model without cameras or images");
  for (const auto& [id, cam] : m.cameras) {
    if (id != cam.id || cam.width <= 0 || cam.height <= 0 || cam.params.size() < 3) finding("bad camera");
  }
  std::set<uint32_t> image_ids;
  for (size_t i = 0; i < m.images.size(); ++i) {
    const ColmapImage& im = m.images[i];
    if (!image_ids.insert(im.id).second) finding("duplicate image id accepted");
    if (m.cameras.count(im.camera_id) == 0) finding("dangling camera id accepted");
    if (im.xys.size() != im.point3d_ids.size()) finding("keypoints and their 3D ids disagree");
    if (i > 0 && !(m.images[i - 1].name < im.name)) finding("images not sorted by unique name");
    // Distorted models are refused with InputError; pinhole ones must convert.
    expect_only_gss_errors([&] { (void)pinhole_camera(m, im); });
  }
  for (size_t i = 0; i < m.points.size(); ++i) {
    if (i > 0 && !(m.points[i - 1].id < m.points[i].id)) finding("points not sorted by unique id");
    for (const auto& [image_id, idx] : m.points[i].track) {
      if (image_ids.count(image_id) == 0) finding("dangling track image id accepted");
      for (const ColmapImage& im : m.images) {
        if (im.id == image_id && idx >= im.xys.size()) finding("track 2D index out of range accepted");
      }
    }
  }
}

}  // namespace gss::fuzz

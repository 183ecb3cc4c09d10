// Fuzz target: the Blender and nerfstudio transforms parsers (core/transforms.h) on one buffer, both of
// them, as text (no files: the parsers never touch the disk). What they return must keep the promises
// of the header: frames present, paths relative and inside the folder, rigid finite matrices, positive
// intrinsics, split lists that name frames, and a finite viewmat for every pose.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "core/transforms.h"
#include "fuzz_common.h"

namespace {

void check_path(const std::string& p) {
  if (p.empty() || p[0] == '/' || p == ".." || p.rfind("../", 0) == 0 || p.rfind("./", 0) == 0)
    gss::fuzz::finding("a path that is empty, absolute, climbing out or not normalised");
}

void check_pose(const gss::TransformsFrame& f) {
  check_path(f.file_path);
  for (double v : f.camera_to_world)
    if (!std::isfinite(v)) gss::fuzz::finding("a non-finite transform_matrix entry");
  if (f.camera_to_world[15] < 0.999 || f.camera_to_world[15] > 1.001) gss::fuzz::finding("a last row that is not 0 0 0 1");
  for (float v : gss::viewmat_from_opengl(f.camera_to_world))
    if (!std::isfinite(v)) gss::fuzz::finding("a non-finite viewmat");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::BlenderTransforms t = gss::parse_blender_transforms(text, "transforms_train.json");
    if (t.frames.empty()) gss::fuzz::finding("a Blender file without frames was accepted");
    if (!(t.camera_angle_x > 0 && t.camera_angle_x < 3.1416)) gss::fuzz::finding("camera_angle_x outside (0, pi)");
    for (const gss::TransformsFrame& f : t.frames) check_pose(f);
  });
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::NerfstudioTransforms t = gss::parse_nerfstudio_transforms(text, "transforms.json");
    if (t.frames.empty()) gss::fuzz::finding("a nerfstudio file without frames was accepted");
    std::set<std::string> names;
    for (const gss::NerfstudioFrame& f : t.frames) {
      check_pose(f.pose);
      names.insert(f.pose.file_path);
      const gss::NerfstudioCamera& c = f.camera;
      if (!(c.fx > 0) || !(c.fy > 0) || !std::isfinite(c.fx) || !std::isfinite(c.fy) || !std::isfinite(c.cx) ||
          !std::isfinite(c.cy) || c.width < 1 || c.height < 1 || c.model.empty())
        gss::fuzz::finding("invalid nerfstudio intrinsics were accepted");
      for (double k : {c.k1, c.k2, c.k3, c.k4, c.p1, c.p2})
        if (!std::isfinite(k)) gss::fuzz::finding("a non-finite distortion coefficient");
    }
    if (names.size() != t.frames.size()) gss::fuzz::finding("two frames with one file_path");
    for (const auto* list : {&t.train_files, &t.test_files})
      for (const std::string& p : *list)
        if (!names.count(p)) gss::fuzz::finding("a split list names no frame");
    if (!t.ply_file_path.empty()) check_path(t.ply_file_path);
  });
  return 0;
}

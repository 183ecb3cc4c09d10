// A pinhole camera: world-to-camera pose and intrinsics (COLMAP/OpenCV axes: +X right, +Y down, +Z forward).
#pragma once
#include <array>

namespace gss {

struct Camera {
  std::array<float, 16> viewmat{};  // world-to-camera 4x4, row-major: x_cam = R x_world + t
  float fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

}  // namespace gss

// Float64 pinhole camera for the CPU references (same conventions as gss::Camera).
#pragma once

namespace gss::ref {

struct Camera {
  double viewmat[16];  // world-to-camera 4x4, row-major: x_cam = R x_world + t
  double fx, fy, cx, cy;
  int width, height;
};

}  // namespace gss::ref

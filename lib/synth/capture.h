// Camera rigs: where each scene's views stand and look. Poses are world-to-camera in double precision,
// COLMAP axes (+X right, +Y down, +Z forward).
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "synth/scene.h"
#include "synth/vec.h"

namespace gss::synth {

struct Intrinsics {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

struct Pose {
  double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major world-to-camera rotation
  double t[3] = {0, 0, 0};                    // x_cam = R x_world + t

  Vec3 to_camera(Vec3 p) const {
    return {R[0] * p.x + R[1] * p.y + R[2] * p.z + t[0], R[3] * p.x + R[4] * p.y + R[5] * p.z + t[1],
            R[6] * p.x + R[7] * p.y + R[8] * p.z + t[2]};
  }
  Vec3 to_world_dir(Vec3 d) const {  // R^T d
    return {R[0] * d.x + R[3] * d.y + R[6] * d.z, R[1] * d.x + R[4] * d.y + R[7] * d.z,
            R[2] * d.x + R[5] * d.y + R[8] * d.z};
  }
  Vec3 centre() const { return to_world_dir(Vec3{-t[0], -t[1], -t[2]}); }  // -R^T t
};

Intrinsics make_intrinsics(int width, int height, double fov_y_deg);
Pose look_from(Vec3 eye, Vec3 target, Vec3 up);
Camera to_camera(const Pose& pose, const Intrinsics& k);  // the project's float camera

// `views` poses for the scene's rig; jitter comes from the seed.
std::vector<Pose> make_rig(const Scene& scene, int views, uint64_t seed);

// Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0, and back.
void rotation_to_quaternion(const double R[9], double q[4]);
void quaternion_to_rotation(const double q[4], double R[9]);

}  // namespace gss::synth

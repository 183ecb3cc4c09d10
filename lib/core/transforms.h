// NeRF-style capture files, parsed from their text with no file or image access (so they can be fuzzed):
// Blender / NeRF-synthetic transforms_train.json and transforms_test.json, and nerfstudio's
// transforms.json. Every problem throws gss::InputError "<file>: <field>: <problem>", e.g.
// "transforms_train.json: frames[3].transform_matrix: expected 4x4 numbers".
//
// Paths (file_path, the split lists, ply_file_path) are checked to be relative and inside the capture
// folder, and normalised: '/'-separated, without "./" or "a/../". A transform_matrix must be a rigid
// camera-to-world matrix: 4x4 numbers, a rotation (orthonormal within 1e-3, no mirror), last row 0 0 0 1.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace gss {

// A frame's image and pose as the file gives them.
struct TransformsFrame {
  std::string file_path;                     // relative to the file's folder, normalised
  std::array<double, 16> camera_to_world{};  // row-major, OpenGL axes: the camera looks down -Z, +Y is up
};

// One of transforms_train.json / transforms_test.json.
struct BlenderTransforms {
  double camera_angle_x = 0;             // horizontal field of view in radians, in (0, pi)
  std::vector<TransformsFrame> frames;   // file_path with ".png" added when it has no image extension
};

// The intrinsics of one nerfstudio frame: its own keys where it has them, else the file's.
struct NerfstudioCamera {
  std::string model;  // PINHOLE, SIMPLE_PINHOLE, OPENCV, OPENCV_FISHEYE or EQUIRECTANGULAR
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
  int width = 0, height = 0;
  double k1 = 0, k2 = 0, k3 = 0, k4 = 0, p1 = 0, p2 = 0;  // absent keys are 0
};

struct NerfstudioFrame {
  TransformsFrame pose;
  NerfstudioCamera camera;
};

struct NerfstudioTransforms {
  std::vector<NerfstudioFrame> frames;  // in file order
  // The file's split: train_filenames and test_filenames (val_filenames when there is no test list),
  // normalised like file_path, each naming a frame. has_split is false when the file has no lists.
  bool has_split = false;
  std::vector<std::string> train_files, test_files;
  std::string ply_file_path;  // initial points (x y z red green blue), normalised; "" when absent
};

// `file` names the source in error messages.
BlenderTransforms parse_blender_transforms(const std::string& text, const std::string& file);
NerfstudioTransforms parse_nerfstudio_transforms(const std::string& text, const std::string& file);

// gsscale's world-to-camera viewmat (OpenCV axes: +X right, +Y down, +Z forward; row-major) of an OpenGL
// camera-to-world matrix: the camera's Y and Z axes flipped, then the rigid inverse [R^T, -R^T t].
std::array<float, 16> viewmat_from_opengl(const std::array<double, 16>& camera_to_world);

}  // namespace gss

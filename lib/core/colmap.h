// COLMAP sparse-model reader (cameras, images, points3D; binary and text). Every malformed input throws
// gss::InputError naming the file and the problem; counts are checked against the bytes that remain
// before anything is reserved, so a corrupt header cannot make the reader allocate or crash.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/lens.h"
#include "gsscale/camera.h"

namespace gss {

struct ColmapCamera {
  uint32_t id = 0;
  std::string model;  // COLMAP's model name, e.g. "PINHOLE"
  int model_id = 0;   // COLMAP's numeric model id (0 SIMPLE_PINHOLE, 1 PINHOLE, 2 SIMPLE_RADIAL, ...)
  int width = 0, height = 0;
  std::vector<double> params;  // exactly as many as the model takes
};

struct ColmapImage {
  uint32_t id = 0;
  double qvec[4] = {1, 0, 0, 0};  // (w, x, y, z), world-to-camera, as stored (not renormalised)
  double tvec[3] = {0, 0, 0};     // world-to-camera translation
  uint32_t camera_id = 0;
  std::string name;
  std::vector<std::array<double, 2>> xys;  // 2D keypoints in pixels
  std::vector<int64_t> point3d_ids;        // one per keypoint; -1 = not triangulated
};

struct ColmapPoint {
  uint64_t id = 0;
  double xyz[3] = {0, 0, 0};
  uint8_t rgb[3] = {0, 0, 0};
  double error = 0;
  std::vector<std::pair<uint32_t, uint32_t>> track;  // (image_id, point2d_idx)
};

struct ColmapModel {
  std::map<uint32_t, ColmapCamera> cameras;
  std::vector<ColmapImage> images;  // sorted by name
  std::vector<ColmapPoint> points;  // sorted by id, so binary and text copies of a model read alike
  std::string source_dir;           // the model folder that was read
  std::string cameras_file;         // the cameras file that was read, for error messages downstream
};

// Reads the model in `dir`: a model folder holding cameras/images/points3D as .bin or .txt (binary is
// preferred when both exist), or a capture root, in which case sparse/0 and then sparse are tried.
ColmapModel read_colmap_model(const std::string& dir);
// True when `dir` holds a model read_colmap_model would read (any of the three files in one of the places
// it looks), complete or not: a partial model is still a COLMAP capture whose error names the missing file.
bool has_colmap_model(const std::string& dir);
ColmapModel read_colmap_binary(const std::string& dir);  // cameras.bin, images.bin, points3D.bin
ColmapModel read_colmap_text(const std::string& dir);    // cameras.txt, images.txt, points3D.txt

// The pinhole camera of an image: PINHOLE and SIMPLE_PINHOLE are used as they are; any distorted model
// throws InputError naming the model, camera id and file, and pointing at `colmap image_undistorter`.
Camera pinhole_camera(const ColmapModel& model, const ColmapImage& image);

// The lens of a distorted camera that undistortion on load supports (core/lens.h): SIMPLE_RADIAL, RADIAL
// (OPENCV with the unused terms zero) and OPENCV, at the camera's size. False for any other model.
bool colmap_lens(const ColmapCamera& camera, LensParams* out);

}  // namespace gss

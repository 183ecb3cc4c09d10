// What a capture format's reader hands Dataset::open: the frames at full resolution with their cameras,
// where reduced copies belong, how the split is made, and the points. Dataset::open does the rest the
// same way for every format: presence and size checks, downscaling and its cache, the split, and the
// decode of every image before training.
#pragma once
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/image_decode.h"
#include "core/lens.h"
#include "gsscale/camera.h"
#include "gsscale/dataset.h"

namespace gss {

struct Dataset::Lens {
  LensParams source;   // the distorted camera the file was taken with
  LensParams pinhole;  // the camera the view presents (before downscale)
};

struct SourceFrame {
  std::string name;          // the view's name: its image's path under SourceCapture::image_root, '/'-separated
  std::string path;          // the full-resolution image file
  std::string reduced_name;  // the reduced copy's path under SourceCapture::reduced_root
  Camera camera;             // at full resolution: the file's size, or the undistorted size with a lens
  std::shared_ptr<const Dataset::Lens> lens;  // the distorted camera when undistorting on load, else null
  std::string camera_origin;  // where the camera comes from, for size messages ("…/cameras.bin")
  bool test = false;          // the file's split, when SourceCapture::split_from_file
};

struct SourceCapture {
  CaptureFormat format = CaptureFormat::colmap;
  std::string image_root;    // the folder the names are relative to
  std::string listed_by;     // who lists the frames, for the missing-images message ("in the model")
  std::string reduced_root;  // where reduced copies are looked for and made (downscale > 1)
  std::string cache_key;     // names the user cache folder used when reduced_root cannot be written
  bool split_from_file = false;  // SourceFrame::test holds the split; otherwise every test_every-th by name
  std::vector<SourceFrame> frames;
  PointCloud points;
  size_t unregistered = 0;   // image files in the folder that the capture does not list
};

// The readers; each throws gss::InputError naming the file and the field at fault.
SourceCapture read_colmap_source(const std::string& dir, const DatasetOptions& options);
SourceCapture read_blender_source(const std::string& dir, const DatasetOptions& options);
SourceCapture read_nerfstudio_source(const std::string& dir, const DatasetOptions& options);

// One gss::InputError listing (up to 10 by name) the frames whose image exists neither at full
// resolution nor, with downscale > 1, as a reduced copy.
void check_images_present(const std::string& dir, const SourceCapture& capture, int downscale);

}  // namespace gss

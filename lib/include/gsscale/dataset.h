// Captures as training views. gss::Dataset::open(dir, gss::DatasetOptions{...}) reads one of
//   COLMAP      a model (sparse/0, sparse or dir itself) and images/ (or images_dir);
//   Blender     NeRF-synthetic transforms_train.json + transforms_test.json (transforms_val.json is ignored):
//               camera_angle_x, per frame file_path (".png" added when it has no extension) and an OpenGL
//               camera-to-world transform_matrix; fx = fy = W / (2 tan(camera_angle_x / 2)), principal point
//               at the image centre; the files are the split; no points;
//   nerfstudio  transforms.json: fl_x fl_y cx cy w h (and k1 k2 k3 k4 p1 p2) per frame or for the file,
//               camera_model, file_path, transform_matrix as above, optional train_filenames and
//               test_filenames (else every test_every-th frame by name) and ply_file_path (initial points),
// tried in that order (gss::detect_capture_format), as pinhole cameras scaled to the chosen resolution,
// a train/test split, the initial points and lazily decoded images behind a memory-capped LRU cache.
// gss::colmap_camera: the camera of one image of a COLMAP model, at the model's own resolution.
//
// Pixel values: images are read with OpenImageIO and converted to float in 0..1 (8/16-bit PNG, JPEG,
// TIFF; EXR as stored). They are treated as sRGB-encoded values and used directly, as 3DGS does: no
// linearisation, no colour management, no EXIF rotation (COLMAP ignores it too). Grey images are
// replicated to RGB.
//
// Alpha: with alpha = "composite" (the default) an RGBA image is composited over `background` and the
// result is RGB [H, W, 3]. With alpha = "mask" every image is [H, W, 4]: RGB as stored (not composited)
// plus the alpha channel as a mask (1 where the file has no alpha), for a loss that ignores masked pixels.
//
// Downscale N: a reduced copy is used where it exists (within a pixel of camera / N, so other tools'
// rounding is accepted): COLMAP DIR/images_N/<name>; Blender and nerfstudio the image's folder with _N
// (images/a.png -> images_N/a.png as nerfstudio writes them, train/r_0.png -> train_N/r_0.png). Otherwise
// the original is area-averaged to round(size / N) on first load and written there if those folders can
// be written (a folder granting no write permission counts as unwritable, even for root), else under the
// same relative name to $XDG_CACHE_HOME/gsscale/images/<hash of the image folder (COLMAP) or capture
// folder and N>/. The written copy uses the original's
// format through write_image (PNG/JPEG 8-bit, EXR float), so a 16-bit PNG capture is cached as 8-bit.
// Intrinsics are divided by N; width and height are the reduced image's.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/image.h"
#include "gsscale/errors.h"
#include "gsscale/export.h"

namespace gss {

// How a capture describes its cameras (see the header comment).
enum class CaptureFormat { colmap, blender, nerfstudio };

// The format Dataset::open would read `dir` as: a COLMAP model (complete or not) first, then
// transforms_train.json, then transforms.json. Throws gss::InputError naming what it looked for.
GSS_API CaptureFormat detect_capture_format(const std::string& dir);

struct DatasetOptions {
  std::string images_dir;  // COLMAP only: default DIR/images
  int downscale = 1;       // 1, or N: DIR/images_N if present, else resized once and cached
  int test_every = 8;  // every test_every-th view by sorted name is a test view; 0 = none (not for Blender,
                       // whose files are the split, nor nerfstudio with train_filenames)
  size_t cache_bytes = 2ull << 30;  // cap on decoded pixels held in memory
  std::string alpha = "composite";  // or "mask" (see the header comment)
  std::array<float, 3> background{0, 0, 0};  // composite colour for alpha = "composite"
  // COLMAP SIMPLE_RADIAL, RADIAL and OPENCV cameras, nerfstudio frames with non-zero k1..p2: false =
  // refuse them (the error names the model or the coefficients); true = undistort each image on load to
  // the pinhole camera COLMAP's image_undistorter would choose (no blank pixels), bilinear, in memory (not
  // cached on disk). Fisheye and equirectangular cameras are refused either way.
  bool undistort = false;
  // A part of the capture (a scale-out cell, gsscale/partition.h): non-empty view_subset keeps only the
  // views with these names (the split is made first, so each keeps its train/test role, and only these
  // are decoded); non-empty point_subset keeps only these initial points (indices into the capture's
  // points, in the order given). Empty: all of them. A name or index the capture lacks is an InputError.
  std::vector<std::string> view_subset;
  std::vector<uint32_t> point_subset;
  // false: open checks every image's header against its camera but decodes none (the pixels are decoded
  // on first use): for a caller that needs only the cameras and points, such as a scale-out plan.
  bool decode_images = true;
};

// The capture's initial points in file order: COLMAP's SfM points, nerfstudio's ply_file_path; none for Blender.
struct PointCloud {
  std::vector<std::array<float, 3>> xyz;
  std::vector<std::array<uint8_t, 3>> rgb;
  size_t size() const { return xyz.size(); }
};

class GSS_API Dataset {
 public:
  struct View {
    std::string name;        // the image's path under the image folder (COLMAP) or capture folder, '/'-separated
    Camera camera;           // intrinsics scaled by the downscale factor; width/height = loaded image size
    std::string image_path;  // the file the pixels come from (full or reduced resolution)
    bool test = false;
  };

  // Reads the capture under `dir` (see the header comment) and checks every image file against its
  // camera, then decodes each once (unless options.decode_images is false). Throws gss::InputError naming
  // the file and the field for a malformed capture file, a distorted camera (unless undistorting), images
  // it lists but the folder lacks (one message listing them), or an image whose size disagrees with its
  // camera (or, for Blender, with the other frames). COLMAP: images on disk the model does not list are ignored with a one-line warning.
  static Dataset open(const std::string& dir, const DatasetOptions& options = {});

  struct Lens;  // a distorted camera and the pinhole camera it is undistorted to (library-side)

  Dataset(Dataset&&) noexcept;
  Dataset& operator=(Dataset&&) noexcept;
  ~Dataset();

  size_t size() const { return views_.size(); }
  const View& view(size_t i) const { return views_.at(i); }
  const std::vector<size_t>& train_views() const { return train_; }
  const std::vector<size_t>& test_views() const { return test_; }
  const PointCloud& points() const { return points_; }
  std::vector<Camera> cameras() const;
  const DatasetOptions& options() const { return options_; }
  CaptureFormat format() const { return format_; }
  // COLMAP: image files in the folder that the model does not list (ignored); 0 for the other formats.
  size_t unregistered_count() const { return unregistered_; }
  // Where reduced-resolution images are written when they have to be made ("" for downscale 1).
  const std::string& downscale_cache_dir() const { return cache_dir_; }

  // The pixels of view i, [H, W, 3] (or [H, W, 4] with alpha = "mask"), at the view camera's size.
  // Thread-safe; the first call per view decodes (and, when downscaling without images_N, resizes and
  // writes the reduced file), later calls hit the cache until the view is evicted.
  std::shared_ptr<const Image> image_shared(size_t i) const;
  Image image(size_t i) const { return *image_shared(i); }

  // Decoded bytes currently held by the cache (always <= options().cache_bytes).
  size_t cache_bytes_used() const;

 private:
  struct Cache;
  Dataset();

  DatasetOptions options_;
  CaptureFormat format_ = CaptureFormat::colmap;
  std::vector<View> views_;  // sorted by name
  std::vector<std::shared_ptr<const Lens>> lenses_;  // per view: distorted source camera, or null
  std::vector<std::string> source_paths_;  // per view: the full-resolution file (resized when image_path is absent)
  std::vector<size_t> train_, test_;
  PointCloud points_;
  size_t unregistered_ = 0;
  std::string cache_dir_;
  std::unique_ptr<Cache> cache_;
};

// The pinhole camera of the image named `image_name` in the COLMAP model at `dir` (a model folder, or a
// capture root with sparse/0 or sparse), at the size the model gives it. Throws gss::InputError when the
// model cannot be read, has no such image (the message lists some it has), or the camera is distorted.
GSS_API Camera colmap_camera(const std::string& dir, const std::string& image_name);

}  // namespace gss

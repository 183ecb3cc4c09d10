// COLMAP captures. gss::Dataset: a capture (sparse/0 or sparse, images/) as training views: pinhole
// cameras scaled to the chosen resolution, a train/test split, the SfM points and lazily decoded images
// behind a memory-capped LRU cache (gss::Dataset::open(dir, gss::DatasetOptions{...})).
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
// Downscale N: DIR/images_N/<name> is used where it exists (within a pixel of camera / N, so other tools'
// rounding is accepted); otherwise the original is area-averaged to round(size / N) on first load and
// written under the same name to DIR/images_N/ if that can be written, else to
// $XDG_CACHE_HOME/gsscale/images/<hash of the image folder and N>/. The written copy uses the original's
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

struct DatasetOptions {
  std::string images_dir;  // default DIR/images
  int downscale = 1;       // 1, or N: DIR/images_N if present, else resized once and cached
  int test_every = 8;      // every test_every-th view by sorted name is a test view; 0 = no test split
  size_t cache_bytes = 2ull << 30;  // cap on decoded pixels held in memory
  std::string alpha = "composite";  // or "mask" (see the header comment)
  std::array<float, 3> background{0, 0, 0};  // composite colour for alpha = "composite"
  // SIMPLE_RADIAL, RADIAL and OPENCV cameras: false = refuse them (the error names the model and points
  // at `colmap image_undistorter`); true = undistort each image on load to the pinhole camera COLMAP's
  // image_undistorter would choose (no blank pixels), bilinear, in memory (not cached on disk).
  bool undistort = false;
};

// The SfM points of the model, in model order.
struct PointCloud {
  std::vector<std::array<float, 3>> xyz;
  std::vector<std::array<uint8_t, 3>> rgb;
  size_t size() const { return xyz.size(); }
};

class GSS_API Dataset {
 public:
  struct View {
    std::string name;        // the image name in the model (may contain sub-folders)
    Camera camera;           // intrinsics scaled by the downscale factor; width/height = loaded image size
    std::string image_path;  // the file the pixels come from (full or reduced resolution)
    bool test = false;
  };

  // Reads the COLMAP model under `dir` (sparse/0, sparse or dir itself) and checks every image file
  // against its camera. Throws gss::InputError for a distorted camera model, images the model lists but
  // the folder lacks (one message listing them), or an image whose size disagrees with its camera.
  // Images on disk the model does not list are ignored with a one-line warning on stderr.
  static Dataset open(const std::string& dir, const DatasetOptions& options = {});

  struct Lens;  // a distorted COLMAP camera and the pinhole camera it is undistorted to (library-side)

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
  // Image files in the folder that the model does not list (ignored).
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

// Dataset: a capture's frames (train/colmap_source.cpp, train/transforms_source.cpp) -> views. Everything
// that can be checked without decoding pixels (the capture files, file presence, image headers against
// cameras) is checked in open(), and then every image is decoded once, so a bad capture fails before
// training starts rather than at step 5000 when the bad view is first drawn. The parts: the decode and
// resize (core/image_decode.h), the lens (core/lens.h), the reduced copies (train/reduced_images.h) and
// the decoded-image cache (train/image_cache.h).
#include "gsscale/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "core/colmap.h"
#include "core/image_decode.h"
#include "core/lens.h"
#include "gsscale/errors.h"
#include "train/capture_source.h"
#include "train/image_cache.h"
#include "train/reduced_images.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

void check_options(const std::string& dir, const DatasetOptions& options) {
  if (options.downscale < 1) {
    throw InputError("dataset '" + dir + "': downscale must be >= 1, got " + std::to_string(options.downscale));
  }
  if (options.test_every < 0) {
    throw InputError("dataset '" + dir + "': test_every must be >= 0, got " + std::to_string(options.test_every));
  }
  if (options.alpha != "composite" && options.alpha != "mask") {
    throw InputError("dataset '" + dir + "': alpha must be \"composite\" or \"mask\", got \"" + options.alpha + "\"");
  }
}

SourceCapture read_source(CaptureFormat format, const std::string& dir, const DatasetOptions& options) {
  switch (format) {
    case CaptureFormat::colmap:
      return read_colmap_source(dir, options);
    case CaptureFormat::blender:
      return read_blender_source(dir, options);
    case CaptureFormat::nerfstudio:
      break;
  }
  return read_nerfstudio_source(dir, options);
}

InputError size_error(const std::string& path, int w, int h, const SourceFrame& f, int cw, int ch) {
  return InputError("image '" + path + "' is " + std::to_string(w) + "x" + std::to_string(h) + " but its camera in '" +
                    f.camera_origin + "' is " + std::to_string(cw) + "x" + std::to_string(ch));
}

void check_file_size(const std::string& path, const SourceFrame& f, int cw, int ch) {
  const auto [w, h] = image_file_size(path);
  if (w != cw || h != ch) throw size_error(path, w, h, f, cw, ch);
}

// One frame's view at downscale N, its image file checked against its camera by header. `*make` is set
// when the reduced copy does not exist yet (image_path is then filled in by place_reduced_copies).
Dataset::View frame_view(const SourceFrame& f, int N, const fs::path& reduced_root, bool* make) {
  const Camera& full_cam = f.camera;
  Dataset::View v;
  v.name = f.name;
  v.camera = full_cam;
  v.test = f.test;
  *make = false;
  if (f.lens) {
    // Undistorted in memory from the original on every load; reduced copies (of distorted frames) are unused.
    check_file_size(f.path, f, f.lens->source.width, f.lens->source.height);
    v.image_path = f.path;
    v.camera.width = reduced_size(full_cam.width, N);
    v.camera.height = reduced_size(full_cam.height, N);
  } else if (N == 1) {
    check_file_size(f.path, f, full_cam.width, full_cam.height);
    v.image_path = f.path;
  } else {
    int w = reduced_size(full_cam.width, N), h = reduced_size(full_cam.height, N);
    const fs::path small = reduced_root / f.reduced_name;
    if (is_file(small)) {
      // Someone else's images_N may round differently; anything further off is the wrong folder.
      const auto [sw, sh] = image_file_size(small.string());
      if (std::abs(sw - full_cam.width / static_cast<double>(N)) >= 1.0 ||
          std::abs(sh - full_cam.height / static_cast<double>(N)) >= 1.0) {
        throw InputError("image '" + small.string() + "' is " + std::to_string(sw) + "x" + std::to_string(sh) +
                         " but its camera (" + std::to_string(full_cam.width) + "x" + std::to_string(full_cam.height) +
                         ") downscaled by " + std::to_string(N) + " is " + std::to_string(w) + "x" + std::to_string(h));
      }
      w = sw;
      h = sh;
      v.image_path = small.string();
    } else {
      check_file_size(f.path, f, full_cam.width, full_cam.height);
      *make = true;
    }
    v.camera.width = w;
    v.camera.height = h;
  }
  if (N > 1) {
    const float s = 1.0f / static_cast<float>(N);
    v.camera.fx *= s;
    v.camera.fy *= s;
    v.camera.cx *= s;
    v.camera.cy *= s;
  }
  return v;
}

// Reorders `items` so that items[k] becomes the old items[order[k]].
template <typename T>
void permute(std::vector<T>& items, const std::vector<size_t>& order) {
  std::vector<T> out;
  out.reserve(items.size());
  for (size_t i : order) out.push_back(std::move(items[i]));
  items = std::move(out);
}

// Where the reduced copies still to make go (train/reduced_images.h), set as those views' image paths; a
// stale file of the wrong size there is removed. Returns the folder ("" for downscale 1).
std::string place_reduced_copies(const std::string& dir, const SourceCapture& cap, int N,
                                 const std::vector<size_t>& to_make, std::vector<Dataset::View>& views) {
  if (to_make.empty()) return N > 1 ? cap.reduced_root : std::string();
  std::vector<std::string> names;
  for (size_t i : to_make) names.push_back(cap.frames[i].reduced_name);
  const fs::path target = reduced_images_folder(dir, cap.reduced_root, names, cap.cache_key);
  for (size_t i : to_make) {
    Dataset::View& v = views[i];
    v.image_path = (target / cap.frames[i].reduced_name).string();
    remove_if_not_sized(v.image_path, v.camera.width, v.camera.height);
  }
  return target.string();
}

// The view indices sorted by name (COLMAP's model is sorted already; sorted again to not depend on it).
std::vector<size_t> name_order(const std::vector<Dataset::View>& views) {
  std::vector<size_t> order(views.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return views[a].name < views[b].name; });
  return order;
}

// The indices of the views named in `names` (DatasetOptions::view_subset), in the views' own order.
std::vector<size_t> subset_order(const std::vector<Dataset::View>& views, const std::string& dir,
                                 const std::vector<std::string>& names) {
  std::vector<std::string> wanted = names;
  std::sort(wanted.begin(), wanted.end());
  wanted.erase(std::unique(wanted.begin(), wanted.end()), wanted.end());
  std::vector<size_t> kept;
  for (size_t i = 0; i < views.size(); ++i)
    if (std::binary_search(wanted.begin(), wanted.end(), views[i].name)) kept.push_back(i);
  if (kept.size() != wanted.size())
    for (const std::string& name : wanted)
      if (std::none_of(views.begin(), views.end(), [&](const Dataset::View& v) { return v.name == name; }))
        throw InputError("dataset '" + dir + "': DatasetOptions::view_subset names '" + name + "', which the capture lacks");
  return kept;
}

// The initial points at `indices` (DatasetOptions::point_subset), in that order.
PointCloud point_subset(const PointCloud& points, const std::string& dir, const std::vector<uint32_t>& indices) {
  PointCloud out;
  out.xyz.reserve(indices.size());
  out.rgb.reserve(indices.size());
  for (uint32_t i : indices) {
    if (i >= points.size())
      throw InputError("dataset '" + dir + "': DatasetOptions::point_subset holds index " + std::to_string(i) +
                       " but the capture has " + std::to_string(points.size()) + " points");
    out.xyz.push_back(points.xyz[i]);
    out.rgb.push_back(points.rgb[i]);
  }
  return out;
}

// Every image is decoded once (and cached up to the cap), so an unreadable or truncated one is refused
// before training starts instead of in the step or evaluation that first needs it.
void decode_every_image(const Dataset& ds) {
  std::vector<std::string> errors(ds.size());
  const long long n = static_cast<long long>(ds.size());
#pragma omp parallel for schedule(dynamic)
  for (long long i = 0; i < n; ++i) {
    try {
      ds.image_shared(size_t(i));
    } catch (const std::exception& e) {
      errors[size_t(i)] = e.what();
    }
  }
  for (const std::string& e : errors)  // the first bad image by sorted name, whatever the thread timing
    if (!e.empty()) throw InputError(e);
}

}  // namespace

struct Dataset::Cache {
  explicit Cache(size_t cap_bytes) : images(cap_bytes) {}
  ImageCache images;
  std::mutex resize_mutex;  // one reduced-file write at a time (the temp-file name is per target)
};

Dataset::Dataset() = default;
Dataset::Dataset(Dataset&&) noexcept = default;
Dataset& Dataset::operator=(Dataset&&) noexcept = default;
Dataset::~Dataset() = default;

CaptureFormat detect_capture_format(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError("dataset '" + dir + "': not a directory");
  if (has_colmap_model(dir)) return CaptureFormat::colmap;
  if (is_file(fs::path(dir) / "transforms_train.json")) return CaptureFormat::blender;
  if (is_file(fs::path(dir) / "transforms.json")) return CaptureFormat::nerfstudio;
  throw InputError("dataset '" + dir + "': no capture found: looked for a COLMAP model (cameras, images and points3D "
                   ".bin or .txt in the folder, in sparse/0 and in sparse), transforms_train.json (Blender / "
                   "NeRF-synthetic) and transforms.json (nerfstudio)");
}

// The steps: the options, the capture's frames (per format), a view per frame checked against its image's
// header, the folder of the reduced copies still to make, the name order and split, the decode of every image.
Dataset Dataset::open(const std::string& dir, const DatasetOptions& options) {
  check_options(dir, options);
  const CaptureFormat format = detect_capture_format(dir);
  SourceCapture cap = read_source(format, dir, options);
  Dataset ds;
  ds.options_ = options;
  ds.options_.images_dir = cap.image_root;
  ds.format_ = format;
  ds.unregistered_ = cap.unregistered;
  ds.cache_ = std::make_unique<Cache>(options.cache_bytes);
  const int N = options.downscale;

  std::vector<size_t> to_make;  // views whose reduced file does not exist yet
  for (const SourceFrame& f : cap.frames) {
    bool make = false;
    ds.views_.push_back(frame_view(f, N, cap.reduced_root, &make));
    if (make) to_make.push_back(ds.views_.size() - 1);
    ds.source_paths_.push_back(f.path);
    ds.lenses_.push_back(f.lens);
  }
  ds.cache_dir_ = place_reduced_copies(dir, cap, N, to_make, ds.views_);

  // Name order, then the split: the capture's own, or every test_every-th view.
  const std::vector<size_t> order = name_order(ds.views_);
  permute(ds.views_, order);
  permute(ds.source_paths_, order);
  permute(ds.lenses_, order);
  for (size_t i = 0; i < ds.views_.size(); ++i) {
    bool& test = ds.views_[i].test;
    if (!cap.split_from_file) test = options.test_every > 0 && i % static_cast<size_t>(options.test_every) == 0;
    (test ? ds.test_ : ds.train_).push_back(i);
  }

  if (!options.view_subset.empty()) {  // a scale-out cell: its views only, each in its role from the split
    const std::vector<size_t> kept = subset_order(ds.views_, dir, options.view_subset);
    permute(ds.views_, kept);
    permute(ds.source_paths_, kept);
    permute(ds.lenses_, kept);
    ds.train_.clear();
    ds.test_.clear();
    for (size_t i = 0; i < ds.views_.size(); ++i) (ds.views_[i].test ? ds.test_ : ds.train_).push_back(i);
  }
  if (options.decode_images) decode_every_image(ds);
  ds.points_ = options.point_subset.empty() ? std::move(cap.points) : point_subset(cap.points, dir, options.point_subset);
  return ds;
}

std::vector<Camera> Dataset::cameras() const {
  std::vector<Camera> out;
  out.reserve(views_.size());
  for (const View& v : views_) out.push_back(v.camera);
  return out;
}

size_t Dataset::cache_bytes_used() const {
  return cache_->images.bytes();
}

std::shared_ptr<const Image> Dataset::image_shared(size_t i) const {
  const View& v = views_.at(i);
  Cache& c = *cache_;
  if (std::shared_ptr<const Image> hit = c.images.find(i)) return hit;
  // Decode outside the lock so threads loading different views overlap.
  const AlphaHandling alpha{options_.alpha == "mask", options_.background};
  std::shared_ptr<Image> img;
  if (const Lens* lens = lenses_[i].get()) {
    Image pin = undistort_image(decode_training_image(v.image_path, alpha), lens->source, lens->pinhole);
    if (pin.width != v.camera.width || pin.height != v.camera.height) {
      pin = resize_area(pin, v.camera.width, v.camera.height);
    }
    img = std::make_shared<Image>(std::move(pin));
  } else {
    if (!is_file(v.image_path)) {
      std::lock_guard<std::mutex> lock(c.resize_mutex);
      if (!is_file(v.image_path)) make_reduced_copy(source_paths_[i], v.image_path, v.camera.width, v.camera.height);
    }
    img = std::make_shared<Image>(decode_training_image(v.image_path, alpha));
  }
  if (img->width != v.camera.width || img->height != v.camera.height) {
    throw InputError("image '" + v.image_path + "' is " + std::to_string(img->width) + "x" +
                     std::to_string(img->height) + " but its camera is " + std::to_string(v.camera.width) + "x" +
                     std::to_string(v.camera.height));
  }
  return c.images.insert(i, std::move(img));
}

}  // namespace gss

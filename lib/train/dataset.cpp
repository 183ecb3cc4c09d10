// Dataset: a capture's frames (train/colmap_source.cpp, train/transforms_source.cpp) -> views. Everything
// that can be checked without decoding pixels (the capture files, file presence, image headers against
// cameras) is checked in open(), and then every image is decoded once, so a bad capture fails before
// training starts rather than at step 5000 when the bad view is first drawn.
#include "train/dataset.h"

#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <list>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <unordered_map>
#include <utility>

#include "core/bytes.h"
#include "core/colmap.h"
#include "core/env.h"
#include "gsscale/errors.h"
#include "train/capture_source.h"
#include "train/lens.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

// Reduced size for a factor: round half up, so 657 / 2 -> 329 (what ImageMagick's -resize 50% gives).
int reduced(int full, int factor) { return std::max(1, (full + factor / 2) / factor); }

// True when the nearest existing folder at or above `dir` grants nobody write permission: read-only by
// its owner's intent, which root (who may write anyway) respects too, so a shared data folder is left alone.
bool marked_read_only(const fs::path& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec);
  while (!p.empty() && !fs::exists(p, ec)) {
    if (p == p.parent_path()) return false;
    p = p.parent_path();
  }
  const fs::perms write = fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write;
  return !p.empty() && (fs::status(p, ec).permissions() & write) == fs::perms::none;
}

// True if files can be created in `dir` (creating it if needed) and it is not marked read-only. Tried
// with a real file rather than permission bits, which do not tell the truth on read-only mounts.
bool writable_dir(const fs::path& dir) {
  if (marked_read_only(dir)) return false;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir, ec)) return false;
  const fs::path probe = dir / (".gsscale_probe_" + std::to_string(::getpid()));
  {
    std::ofstream f(probe);
    if (!f || !(f << "x") || !(f.flush())) return false;
  }
  fs::remove(probe, ec);
  return true;
}

fs::path user_cache_root() {
  const fs::path user = user_cache_dir();
  return user.empty() ? fs::temp_directory_path() : user;
}

// Decodes `path` to float RGB [H, W, 3] (composite) or RGBA [H, W, 4] (mask).
// libjpeg decodes a truncated file without an error (the missing rows come out grey), so a JPEG is
// walked marker by marker: header segments by their lengths, entropy-coded data up to the next marker,
// until the EOI marker. Data after EOI (e.g. an appended video) is allowed.
void check_jpeg_complete(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  const std::vector<unsigned char> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto bad = [&](const std::string& what) { throw InputError("image '" + path + "': " + what); };
  if (b.size() < 4 || b[0] != 0xFF || b[1] != 0xD8) bad("not a JPEG (no start-of-image marker)");
  size_t i = 2;
  while (true) {
    while (i < b.size() && b[i] == 0xFF) ++i;  // fill bytes before a marker
    if (i >= b.size()) bad("truncated JPEG (no end-of-image marker after byte " + std::to_string(i) + ")");
    const unsigned char marker = b[i++];
    if (marker == 0xD9) return;                          // EOI
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length
    if (i + 2 > b.size()) bad("truncated JPEG (segment header at byte " + std::to_string(i) + ")");
    const size_t len = size_t(b[i]) << 8 | b[i + 1];
    if (len < 2 || i + len > b.size()) bad("truncated JPEG (segment at byte " + std::to_string(i) + ")");
    i += len;
    if (marker != 0xDA) continue;  // SOS: entropy-coded data follows, up to the next real marker
    while (true) {
      while (i < b.size() && b[i] != 0xFF) ++i;
      if (i + 1 >= b.size()) bad("truncated JPEG (image data ends at byte " + std::to_string(b.size()) + ")");
      const unsigned char next = b[i + 1];
      if (next == 0x00 || (next >= 0xD0 && next <= 0xD7) || next == 0xFF) {
        i += next == 0xFF ? 1 : 2;  // stuffed byte, restart marker, or fill
        continue;
      }
      ++i;  // at the marker's 0xFF: the outer loop reads it
      break;
    }
  }
}

Image load_pixels(const std::string& path, const DatasetOptions& opt) {
  // Ask for straight (unassociated) colour where the format stores it (PNG, TIFF), so compositing is
  // exact; formats that store premultiplied colour (EXR) say so through the same attribute.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  if (std::string(in->format_name()) == "jpeg") check_jpeg_complete(path);
  const OIIO::ImageSpec& spec = in->spec();
  const int w = spec.width, h = spec.height, nch = spec.nchannels;
  if (w <= 0 || h <= 0 || nch <= 0) throw InputError("image '" + path + "': empty or invalid dimensions");
  std::vector<float> raw(static_cast<size_t>(w) * h * nch);  // [H, W, nch]
  if (!in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, raw.data())) {
    const std::string err = in->geterror();
    throw InputError("image '" + path + "': read failed: " + err);
  }
  int alpha_ch = spec.alpha_channel;
  if (alpha_ch < 0 && (nch == 2 || nch == 4)) alpha_ch = nch - 1;  // grey+alpha / RGBA without a tag
  const bool straight = spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0;
  in->close();

  // Colour channels: the first three that are not alpha, or one grey channel replicated.
  int color[3];
  {
    int found = 0;
    for (int c = 0; c < nch && found < 3; ++c) {
      if (c != alpha_ch) color[found++] = c;
    }
    if (found == 0) throw InputError("image '" + path + "': has only an alpha channel");
    if (found < 3) color[1] = color[2] = color[0];
  }
  const bool mask = opt.alpha == "mask";
  Image out;
  out.width = w;
  out.height = h;
  out.channels = mask ? 4 : 3;
  out.pixels.resize(static_cast<size_t>(w) * h * out.channels);
  const size_t n = static_cast<size_t>(w) * h;
  for (size_t i = 0; i < n; ++i) {
    const float* src = &raw[i * nch];
    float* dst = &out.pixels[i * out.channels];
    const float a = alpha_ch >= 0 ? std::clamp(src[alpha_ch], 0.0f, 1.0f) : 1.0f;
    for (int k = 0; k < 3; ++k) {
      const float v = src[color[k]];
      if (mask) {
        // Straight colour for the mask consumer; premultiplied data is divided back where alpha allows.
        dst[k] = (straight || alpha_ch < 0 || a <= 0.0f) ? v : v / a;
      } else {
        const float premul = straight ? v * a : v;
        dst[k] = premul + opt.background[k] * (1.0f - a);
      }
    }
    if (mask) dst[3] = a;
  }
  return out;
}

// Reads `src`, area-resizes it to w x h and writes it to `dst` in the same format (all channels kept,
// so the reduced copy is a faithful stand-in for the original).
void make_reduced(const std::string& src, const std::string& dst, int w, int h) {
  const std::string ext = fs::path(src).extension().string();
  if (ext == ".jpg" || ext == ".jpeg" || ext == ".JPG" || ext == ".JPEG") check_jpeg_complete(src);
  Image full = read_image(src);
  Image small = resize_area(full, w, h);
  std::error_code ec;
  fs::create_directories(fs::path(dst).parent_path(), ec);
  write_image(dst, small);
}

}  // namespace

Image resize_area(const Image& src, int out_w, int out_h) {
  if (src.width <= 0 || src.height <= 0 || src.channels <= 0 || out_w <= 0 || out_h <= 0 ||
      src.pixels.size() != static_cast<size_t>(src.width) * src.height * src.channels) {
    throw Error("resize_area: invalid image or target size");
  }
  const int C = src.channels;
  // Per output index, the source taps and weights along one axis (weights sum to 1).
  struct Tap {
    int index;
    float weight;
  };
  auto taps_for = [](int in_n, int out_n) {
    std::vector<std::vector<Tap>> taps(out_n);
    const double scale = static_cast<double>(in_n) / out_n;
    for (int o = 0; o < out_n; ++o) {
      const double lo = o * scale, hi = (o + 1) * scale;
      for (int i = static_cast<int>(std::floor(lo)); i < std::min(in_n, static_cast<int>(std::ceil(hi))); ++i) {
        const double overlap = std::min(hi, i + 1.0) - std::max(lo, static_cast<double>(i));
        if (overlap > 1e-12) taps[o].push_back({i, static_cast<float>(overlap / scale)});
      }
    }
    return taps;
  };
  const auto tx = taps_for(src.width, out_w);
  const auto ty = taps_for(src.height, out_h);
  // Horizontal pass then vertical: tmp is [H_in, W_out, C].
  std::vector<float> tmp(static_cast<size_t>(src.height) * out_w * C, 0.0f);
  for (int y = 0; y < src.height; ++y) {
    for (int x = 0; x < out_w; ++x) {
      float* d = &tmp[(static_cast<size_t>(y) * out_w + x) * C];
      for (const Tap& t : tx[x]) {
        const float* s = &src.pixels[(static_cast<size_t>(y) * src.width + t.index) * C];
        for (int c = 0; c < C; ++c) d[c] += t.weight * s[c];
      }
    }
  }
  Image out;
  out.width = out_w;
  out.height = out_h;
  out.channels = C;
  out.pixels.assign(static_cast<size_t>(out_h) * out_w * C, 0.0f);  // [H_out, W_out, C]
  for (int y = 0; y < out_h; ++y) {
    for (const Tap& t : ty[y]) {
      const float* s = &tmp[static_cast<size_t>(t.index) * out_w * C];
      float* d = &out.pixels[static_cast<size_t>(y) * out_w * C];
      for (size_t k = 0; k < static_cast<size_t>(out_w) * C; ++k) d[k] += t.weight * s[k];
    }
  }
  return out;
}

// LRU of decoded images. shared_ptr so an evicted image stays alive for a caller still using it; only
// the bytes the cache itself holds count against the cap.
struct Dataset::Cache {
  std::mutex mutex;
  std::list<size_t> order;  // most recently used first
  std::unordered_map<size_t, std::pair<std::shared_ptr<const Image>, std::list<size_t>::iterator>> entries;
  size_t bytes = 0;
  std::mutex resize_mutex;  // one reduced-file write at a time (the temp-file name is per target)
};

Dataset::Dataset() : cache_(std::make_unique<Cache>()) {}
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

Dataset Dataset::open(const std::string& dir, const DatasetOptions& options) {
  if (options.downscale < 1) {
    throw InputError("dataset '" + dir + "': downscale must be >= 1, got " + std::to_string(options.downscale));
  }
  if (options.test_every < 0) {
    throw InputError("dataset '" + dir + "': test_every must be >= 0, got " + std::to_string(options.test_every));
  }
  if (options.alpha != "composite" && options.alpha != "mask") {
    throw InputError("dataset '" + dir + "': alpha must be \"composite\" or \"mask\", got \"" + options.alpha + "\"");
  }
  const CaptureFormat format = detect_capture_format(dir);
  SourceCapture cap = format == CaptureFormat::colmap    ? read_colmap_source(dir, options)
                      : format == CaptureFormat::blender ? read_blender_source(dir, options)
                                                         : read_nerfstudio_source(dir, options);
  Dataset ds;
  ds.options_ = options;
  ds.options_.images_dir = cap.image_root;
  ds.format_ = format;
  ds.unregistered_ = cap.unregistered;
  const int N = options.downscale;
  const fs::path reduced_root(cap.reduced_root);
  std::error_code ec;

  // Sizes against the headers, and which reduced files exist already.
  std::vector<size_t> to_make;  // views whose reduced file does not exist yet
  auto size_error = [](const std::string& path, int w, int h, const SourceFrame& f, int cw, int ch) {
    return InputError("image '" + path + "' is " + std::to_string(w) + "x" + std::to_string(h) + " but its camera in '" +
                      f.camera_origin + "' is " + std::to_string(cw) + "x" + std::to_string(ch));
  };
  for (SourceFrame& f : cap.frames) {
    const Camera& full_cam = f.camera;
    View v;
    v.name = f.name;
    v.camera = full_cam;
    v.test = f.test;
    const float s = 1.0f / static_cast<float>(N);
    if (f.lens) {
      // Undistorted in memory from the original on every load; reduced copies (of distorted frames) are unused.
      const auto [w, h] = image_file_size(f.path);
      if (w != f.lens->source.width || h != f.lens->source.height)
        throw size_error(f.path, w, h, f, f.lens->source.width, f.lens->source.height);
      v.image_path = f.path;
      v.camera.width = reduced(full_cam.width, N);
      v.camera.height = reduced(full_cam.height, N);
    } else if (N == 1) {
      const auto [w, h] = image_file_size(f.path);
      if (w != full_cam.width || h != full_cam.height) throw size_error(f.path, w, h, f, full_cam.width, full_cam.height);
      v.image_path = f.path;
    } else {
      int w = reduced(full_cam.width, N), h = reduced(full_cam.height, N);
      const fs::path small = reduced_root / f.reduced_name;
      if (is_file(small)) {
        // Someone else's images_N may round differently; anything further off is the wrong folder.
        const auto [sw, sh] = image_file_size(small.string());
        if (std::abs(sw - full_cam.width / static_cast<double>(N)) >= 1.0 ||
            std::abs(sh - full_cam.height / static_cast<double>(N)) >= 1.0) {
          throw InputError("image '" + small.string() + "' is " + std::to_string(sw) + "x" + std::to_string(sh) +
                           " but its camera (" + std::to_string(full_cam.width) + "x" +
                           std::to_string(full_cam.height) + ") downscaled by " + std::to_string(N) + " is " +
                           std::to_string(w) + "x" + std::to_string(h));
        }
        w = sw;
        h = sh;
        v.image_path = small.string();
      } else {
        const auto [fw, fh] = image_file_size(f.path);
        if (fw != full_cam.width || fh != full_cam.height)
          throw size_error(f.path, fw, fh, f, full_cam.width, full_cam.height);
        to_make.push_back(ds.views_.size());
      }
      v.camera.width = w;
      v.camera.height = h;
    }
    if (N > 1) {
      v.camera.fx *= s;
      v.camera.fy *= s;
      v.camera.cx *= s;
      v.camera.cy *= s;
    }
    ds.source_paths_.push_back(f.path);
    ds.lenses_.push_back(f.lens);
    ds.views_.push_back(std::move(v));
  }

  // Where missing reduced files go: beside the originals if every folder they need can be written there,
  // else a per-capture user cache (a read-only capture), under the same relative names.
  if (!to_make.empty()) {
    bool in_place = true;
    std::set<fs::path> probed;
    for (size_t i : to_make) {
      const fs::path name(cap.frames[i].reduced_name);
      const fs::path folder = name.has_parent_path() ? reduced_root / *name.begin() : reduced_root;
      if (probed.insert(folder).second) in_place = in_place && writable_dir(folder);
    }
    fs::path target = reduced_root;
    if (!in_place) {
      // A stable name for the per-capture cache folder.
      target = user_cache_root() / "gsscale" / "images" / hex64(fnv1a(cap.cache_key));
      if (!writable_dir(target)) {
        throw InputError("dataset '" + dir + "': cannot write reduced images to '" + reduced_root.string() +
                         "' nor to '" + target.string() + "'");
      }
    }
    ds.cache_dir_ = target.string();
    for (size_t i : to_make) {
      View& v = ds.views_[i];
      const fs::path p = target / cap.frames[i].reduced_name;
      v.image_path = p.string();
      // A stale cache entry of the wrong size (other rounding, older run) is remade, not trusted.
      if (is_file(p)) {
        bool ok = false;
        try {
          const auto [w, h] = image_file_size(p.string());
          ok = w == v.camera.width && h == v.camera.height;
        } catch (const InputError&) {
        }
        if (!ok) fs::remove(p, ec);
      }
    }
  } else if (N > 1) {
    ds.cache_dir_ = reduced_root.string();
  }

  // Sorted by name (COLMAP's model is sorted already; sort again to not depend on it), then the split:
  // the capture's own, or every test_every-th view.
  std::vector<size_t> order(ds.views_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ds.views_[a].name < ds.views_[b].name; });
  std::vector<View> sorted_views;
  std::vector<std::string> sorted_sources;
  std::vector<std::shared_ptr<const Lens>> sorted_lenses;
  for (size_t i : order) {
    sorted_views.push_back(std::move(ds.views_[i]));
    sorted_sources.push_back(std::move(ds.source_paths_[i]));
    sorted_lenses.push_back(std::move(ds.lenses_[i]));
  }
  ds.views_ = std::move(sorted_views);
  ds.source_paths_ = std::move(sorted_sources);
  ds.lenses_ = std::move(sorted_lenses);
  for (size_t i = 0; i < ds.views_.size(); ++i) {
    bool& test = ds.views_[i].test;
    if (!cap.split_from_file) test = options.test_every > 0 && i % static_cast<size_t>(options.test_every) == 0;
    (test ? ds.test_ : ds.train_).push_back(i);
  }

  // Every image is decoded once now (and cached up to the cap), so an unreadable or truncated one is
  // refused before training starts instead of in the step or evaluation that first needs it.
  {
    std::vector<std::string> errors(ds.views_.size());
    const long long n = static_cast<long long>(ds.views_.size());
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
  ds.points_ = std::move(cap.points);
  return ds;
}

std::vector<Camera> Dataset::cameras() const {
  std::vector<Camera> out;
  out.reserve(views_.size());
  for (const View& v : views_) out.push_back(v.camera);
  return out;
}

size_t Dataset::cache_bytes_used() const {
  std::lock_guard<std::mutex> lock(cache_->mutex);
  return cache_->bytes;
}

std::shared_ptr<const Image> Dataset::image_shared(size_t i) const {
  const View& v = views_.at(i);
  Cache& c = *cache_;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    auto it = c.entries.find(i);
    if (it != c.entries.end()) {
      c.order.splice(c.order.begin(), c.order, it->second.second);
      return it->second.first;
    }
  }
  // Decode outside the lock so threads loading different views overlap.
  std::shared_ptr<Image> img;
  if (const Lens* lens = lenses_[i].get()) {
    Image pin = undistort_image(load_pixels(v.image_path, options_), lens->source, lens->pinhole);
    if (pin.width != v.camera.width || pin.height != v.camera.height) {
      pin = resize_area(pin, v.camera.width, v.camera.height);
    }
    img = std::make_shared<Image>(std::move(pin));
  } else {
    if (!is_file(v.image_path)) {
      std::lock_guard<std::mutex> lock(c.resize_mutex);
      if (!is_file(v.image_path)) make_reduced(source_paths_[i], v.image_path, v.camera.width, v.camera.height);
    }
    img = std::make_shared<Image>(load_pixels(v.image_path, options_));
  }
  if (img->width != v.camera.width || img->height != v.camera.height) {
    throw InputError("image '" + v.image_path + "' is " + std::to_string(img->width) + "x" +
                     std::to_string(img->height) + " but its camera is " + std::to_string(v.camera.width) + "x" +
                     std::to_string(v.camera.height));
  }
  const size_t bytes = img->pixels.size() * sizeof(float);
  std::lock_guard<std::mutex> lock(c.mutex);
  auto it = c.entries.find(i);
  if (it != c.entries.end()) return it->second.first;  // another thread won the race
  if (bytes > options_.cache_bytes) return img;        // larger than the whole cap: do not cache
  while (c.bytes + bytes > options_.cache_bytes && !c.order.empty()) {
    const size_t victim = c.order.back();
    auto vit = c.entries.find(victim);
    c.bytes -= vit->second.first->pixels.size() * sizeof(float);
    c.entries.erase(vit);
    c.order.pop_back();
  }
  c.order.push_front(i);
  c.entries.emplace(i, std::make_pair(std::shared_ptr<const Image>(img), c.order.begin()));
  c.bytes += bytes;
  return img;
}

}  // namespace gss

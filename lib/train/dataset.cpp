// Dataset: COLMAP model + image folder -> views. Everything that can be checked without decoding pixels
// (model, file presence, image headers against cameras) is checked in open(), so a bad capture fails
// before training starts rather than at step 5000 when the bad view is first drawn.
#include "train/dataset.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <list>
#include <mutex>
#include <set>
#include <sstream>
#include <unordered_map>
#include <utility>

#include <unistd.h>

#include "core/colmap.h"
#include "gsscale/errors.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool is_image_file(const fs::path& p) {
  static const std::set<std::string> kExt = {".jpg", ".jpeg", ".png", ".exr", ".tif", ".tiff", ".bmp",
                                             ".webp", ".hdr", ".tga", ".jp2", ".pfm", ".ppm", ".pgm"};
  return kExt.count(lower(p.extension().string())) > 0;
}

bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

// Width and height from the file header only (no pixel decode).
std::pair<int, int> image_size(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const std::pair<int, int> wh{spec.width, spec.height};
  in->close();
  if (wh.first <= 0 || wh.second <= 0) throw InputError("image '" + path + "': empty or invalid dimensions");
  return wh;
}

// Reduced size for a factor: round half up, so 657 / 2 -> 329 (what ImageMagick's -resize 50% gives).
int reduced(int full, int factor) { return std::max(1, (full + factor / 2) / factor); }

// 64-bit FNV-1a: a stable name for the per-capture cache folder.
std::string fnv1a_hex(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// True if files can be created in `dir` (creating it if needed). Tried with a real file rather than
// permission bits, which do not tell the truth for root or read-only mounts.
bool writable_dir(const fs::path& dir) {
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
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x);
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache";
  return fs::temp_directory_path();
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

// COLMAP's distortion models that undistortion supports, in normalised camera coordinates (x/z, y/z).
// SIMPLE_RADIAL and RADIAL are OPENCV with the unused terms zero.
struct LensParams {
  double fx = 0, fy = 0, cx = 0, cy = 0, k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  int width = 0, height = 0;
};

bool lens_params(const ColmapCamera& c, LensParams* out) {
  const std::vector<double>& p = c.params;
  LensParams l;
  if (c.model == "SIMPLE_RADIAL" && p.size() == 4) {
    l.fx = l.fy = p[0];
    l.cx = p[1];
    l.cy = p[2];
    l.k1 = p[3];
  } else if (c.model == "RADIAL" && p.size() == 5) {
    l.fx = l.fy = p[0];
    l.cx = p[1];
    l.cy = p[2];
    l.k1 = p[3];
    l.k2 = p[4];
  } else if (c.model == "OPENCV" && p.size() == 8) {
    l.fx = p[0];
    l.fy = p[1];
    l.cx = p[2];
    l.cy = p[3];
    l.k1 = p[4];
    l.k2 = p[5];
    l.p1 = p[6];
    l.p2 = p[7];
  } else {
    return false;
  }
  l.width = c.width;
  l.height = c.height;
  *out = l;
  return true;
}

// Undistorted normalised (u, v) -> distorted normalised coordinates.
void distort(const LensParams& l, double u, double v, double* ud, double* vd) {
  const double r2 = u * u + v * v;
  const double radial = 1 + l.k1 * r2 + l.k2 * r2 * r2;
  *ud = u * radial + 2 * l.p1 * u * v + l.p2 * (r2 + 2 * u * u);
  *vd = v * radial + 2 * l.p2 * u * v + l.p1 * (r2 + 2 * v * v);
}

// The inverse of distort() by Newton's method with the analytic Jacobian (COLMAP iterates the same
// fixed point with a numeric one; both converge to the same root for sane lenses).
void undistort(const LensParams& l, double ud, double vd, double* u, double* v) {
  double x = ud, y = vd;
  for (int it = 0; it < 100; ++it) {
    double fx, fy;
    distort(l, x, y, &fx, &fy);
    const double ex = fx - ud, ey = fy - vd;
    const double r2 = x * x + y * y;
    const double radial = 1 + l.k1 * r2 + l.k2 * r2 * r2;
    const double dradial = l.k1 + 2 * l.k2 * r2;  // d(radial)/d(r2)
    const double j00 = radial + x * dradial * 2 * x + 2 * l.p1 * y + l.p2 * 6 * x;
    const double j01 = x * dradial * 2 * y + 2 * l.p1 * x + l.p2 * 2 * y;
    const double j10 = y * dradial * 2 * x + 2 * l.p2 * y + l.p1 * 2 * x;
    const double j11 = radial + y * dradial * 2 * y + 2 * l.p2 * x + l.p1 * 6 * y;
    const double det = j00 * j11 - j01 * j10;
    if (!(std::abs(det) > 1e-300)) break;
    const double sx = (j11 * ex - j01 * ey) / det, sy = (j00 * ey - j10 * ex) / det;
    x -= sx;
    y -= sy;
    if (sx * sx + sy * sy < 1e-20) break;
  }
  *u = x;
  *v = y;
}

// The pinhole camera COLMAP's image_undistorter picks with blank_pixels = 0: same focal lengths, the
// image scaled (and the principal point with it) so that the undistorted borders of the distorted image
// just cover the frame, leaving no blank pixels.
LensParams undistorted_pinhole(const LensParams& l) {
  auto to_pinhole = [&](double px, double py, double* ox, double* oy) {
    double u, v;
    undistort(l, (px - l.cx) / l.fx, (py - l.cy) / l.fy, &u, &v);
    *ox = l.fx * u + l.cx;
    *oy = l.fy * v + l.cy;
  };
  const double big = std::numeric_limits<double>::max();
  double left_min = big, left_max = -big, right_min = big, right_max = -big;
  for (int y = 0; y < l.height; ++y) {
    double x0, y0, x1, y1;
    to_pinhole(0.5, y + 0.5, &x0, &y0);
    to_pinhole(l.width - 0.5, y + 0.5, &x1, &y1);
    left_min = std::min(left_min, x0);
    left_max = std::max(left_max, x0);
    right_min = std::min(right_min, x1);
    right_max = std::max(right_max, x1);
  }
  double top_min = big, top_max = -big, bottom_min = big, bottom_max = -big;
  for (int x = 0; x < l.width; ++x) {
    double x0, y0, x1, y1;
    to_pinhole(x + 0.5, 0.5, &x0, &y0);
    to_pinhole(x + 0.5, l.height - 0.5, &x1, &y1);
    top_min = std::min(top_min, y0);
    top_max = std::max(top_max, y0);
    bottom_min = std::min(bottom_min, y1);
    bottom_max = std::max(bottom_max, y1);
  }
  const double max_scale_x = std::max(l.cx / (l.cx - left_max), (l.width - 0.5 - l.cx) / (right_min - l.cx));
  const double max_scale_y = std::max(l.cy / (l.cy - top_max), (l.height - 0.5 - l.cy) / (bottom_min - l.cy));
  const double scale_x = std::clamp(1.0 / max_scale_x, 0.2, 2.0);
  const double scale_y = std::clamp(1.0 / max_scale_y, 0.2, 2.0);
  LensParams p;
  p.fx = l.fx;
  p.fy = l.fy;
  p.width = std::max(1, static_cast<int>(scale_x * l.width));
  p.height = std::max(1, static_cast<int>(scale_y * l.height));
  p.cx = l.cx * p.width / l.width;
  p.cy = l.cy * p.height / l.height;
  return p;
}

// Resamples `src` (taken with lens `l`) into the pinhole camera `p`, bilinear, clamped at the border.
Image undistort_image(const Image& src, const LensParams& l, const LensParams& p) {
  const int C = src.channels;
  Image out;
  out.width = p.width;
  out.height = p.height;
  out.channels = C;
  out.pixels.assign(static_cast<size_t>(p.width) * p.height * C, 0.0f);  // [H, W, C]
  for (int y = 0; y < p.height; ++y) {
    for (int x = 0; x < p.width; ++x) {
      double ud, vd;
      distort(l, (x + 0.5 - p.cx) / p.fx, (y + 0.5 - p.cy) / p.fy, &ud, &vd);
      // Source position in pixel-centre coordinates (pixel i's centre at i).
      const double sx = std::clamp(l.fx * ud + l.cx - 0.5, 0.0, src.width - 1.0);
      const double sy = std::clamp(l.fy * vd + l.cy - 0.5, 0.0, src.height - 1.0);
      const int x0 = std::min(static_cast<int>(sx), src.width - 1), y0 = std::min(static_cast<int>(sy), src.height - 1);
      const int x1 = std::min(x0 + 1, src.width - 1), y1 = std::min(y0 + 1, src.height - 1);
      const float ax = static_cast<float>(sx - x0), ay = static_cast<float>(sy - y0);
      const float* a = &src.pixels[(static_cast<size_t>(y0) * src.width + x0) * C];
      const float* b = &src.pixels[(static_cast<size_t>(y0) * src.width + x1) * C];
      const float* c = &src.pixels[(static_cast<size_t>(y1) * src.width + x0) * C];
      const float* d = &src.pixels[(static_cast<size_t>(y1) * src.width + x1) * C];
      float* o = &out.pixels[(static_cast<size_t>(y) * p.width + x) * C];
      for (int k = 0; k < C; ++k) {
        o[k] = (1 - ay) * ((1 - ax) * a[k] + ax * b[k]) + ay * ((1 - ax) * c[k] + ax * d[k]);
      }
    }
  }
  return out;
}

}  // namespace

struct Dataset::Lens {
  LensParams source;   // the distorted camera the file was taken with
  LensParams pinhole;  // the camera the view presents (before downscale)
};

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
  Dataset ds;
  ds.options_ = options;
  const fs::path images_dir = options.images_dir.empty() ? fs::path(dir) / "images" : fs::path(options.images_dir);
  ds.options_.images_dir = images_dir.string();
  const ColmapModel model = read_colmap_model(dir);
  const int N = options.downscale;

  // Reduced images: images_N beside the full-resolution folder.
  fs::path reduced_dir;
  bool have_reduced_dir = false;
  if (N > 1) {
    fs::path base = images_dir;
    if (!base.has_filename()) base = base.parent_path();  // "images/" -> "images"
    reduced_dir = base.parent_path() / (base.filename().string() + "_" + std::to_string(N));
    std::error_code ec;
    have_reduced_dir = fs::is_directory(reduced_dir, ec);
  }
  std::error_code ec;
  if (!fs::is_directory(images_dir, ec) && !have_reduced_dir) {
    throw InputError("dataset '" + dir + "': image folder '" + images_dir.string() + "' does not exist");
  }

  // Presence: one error listing every missing image (up to 10 by name), not one per run of the trainer.
  std::vector<std::string> missing;
  for (const ColmapImage& im : model.images) {
    const bool full = is_file(images_dir / im.name);
    const bool small = have_reduced_dir && is_file(reduced_dir / im.name);
    if (!full && !small) missing.push_back(im.name);
  }
  if (!missing.empty()) {
    std::ostringstream msg;
    msg << "dataset '" << dir << "': " << missing.size() << " of " << model.images.size()
        << " images in the model are missing from '" << images_dir.string() << "': ";
    for (size_t i = 0; i < missing.size() && i < 10; ++i) msg << (i ? ", " : "") << missing[i];
    if (missing.size() > 10) msg << " and " << (missing.size() - 10) << " more";
    throw InputError(msg.str());
  }

  // Unregistered frames: COLMAP often fails to register some; training on the rest is the norm.
  {
    std::set<std::string> listed;
    for (const ColmapImage& im : model.images) listed.insert(fs::path(im.name).lexically_normal().generic_string());
    const fs::path scan = fs::is_directory(images_dir, ec) ? images_dir : reduced_dir;
    size_t extra = 0;
    for (fs::recursive_directory_iterator it(scan, ec), end; !ec && it != end; it.increment(ec)) {
      if (!it->is_regular_file(ec) || !is_image_file(it->path())) continue;
      if (it->path().filename().string().rfind('.', 0) == 0) continue;  // hidden / our temp files
      const std::string rel = it->path().lexically_relative(scan).generic_string();
      if (!listed.count(rel)) ++extra;
    }
    ds.unregistered_ = extra;
    if (extra > 0) {
      std::cerr << "warning: " << extra << " image(s) in '" << scan.string()
                << "' are not in the COLMAP model (unregistered frames); ignoring them\n";
    }
  }

  // Cameras (distorted models throw here, naming the model) and sizes against the headers.
  std::vector<size_t> to_make;  // views whose reduced file does not exist yet
  // Distorted cameras, when asked to undistort: the pose reader sees their pinhole replacement.
  std::map<uint32_t, std::shared_ptr<const Lens>> lenses;
  ColmapModel cams_only;  // cameras only: all pinhole_camera() reads besides the image itself
  cams_only.cameras = model.cameras;
  cams_only.cameras_file = model.cameras_file;
  cams_only.source_dir = model.source_dir;
  if (options.undistort) {
    for (auto& [id, cam] : cams_only.cameras) {
      LensParams src;
      if (!lens_params(cam, &src)) continue;
      auto lens = std::make_shared<Lens>();
      lens->source = src;
      lens->pinhole = undistorted_pinhole(src);
      cam.model = "PINHOLE";
      cam.model_id = 1;
      cam.width = lens->pinhole.width;
      cam.height = lens->pinhole.height;
      cam.params = {lens->pinhole.fx, lens->pinhole.fy, lens->pinhole.cx, lens->pinhole.cy};
      lenses[id] = lens;
    }
  }

  for (const ColmapImage& im : model.images) {
    const Camera full_cam = pinhole_camera(cams_only, im);
    const auto lens_it = lenses.find(im.camera_id);
    const std::shared_ptr<const Lens> lens = lens_it == lenses.end() ? nullptr : lens_it->second;
    View v;
    v.name = im.name;
    v.camera = full_cam;
    const std::string full_path = (images_dir / im.name).string();
    if (lens) {
      // Undistorted in memory from the original on every load; images_N (of distorted frames) is unused.
      const auto [w, h] = image_size(full_path);
      if (w != lens->source.width || h != lens->source.height) {
        throw InputError("image '" + full_path + "' is " + std::to_string(w) + "x" + std::to_string(h) +
                         " but its camera in '" + model.cameras_file + "' is " + std::to_string(lens->source.width) +
                         "x" + std::to_string(lens->source.height));
      }
      v.image_path = full_path;
      const float s = 1.0f / static_cast<float>(N);
      v.camera.fx *= s;
      v.camera.fy *= s;
      v.camera.cx *= s;
      v.camera.cy *= s;
      v.camera.width = reduced(full_cam.width, N);
      v.camera.height = reduced(full_cam.height, N);
    } else if (N == 1) {
      const auto [w, h] = image_size(full_path);
      if (w != full_cam.width || h != full_cam.height) {
        throw InputError("image '" + full_path + "' is " + std::to_string(w) + "x" + std::to_string(h) +
                         " but its camera in '" + model.cameras_file + "' is " + std::to_string(full_cam.width) +
                         "x" + std::to_string(full_cam.height));
      }
      v.image_path = full_path;
    } else {
      int w = reduced(full_cam.width, N), h = reduced(full_cam.height, N);
      const fs::path small = reduced_dir / im.name;
      if (have_reduced_dir && is_file(small)) {
        // Someone else's images_N may round differently; anything further off is the wrong folder.
        const auto [sw, sh] = image_size(small.string());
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
        const auto [fw, fh] = image_size(full_path);
        if (fw != full_cam.width || fh != full_cam.height) {
          throw InputError("image '" + full_path + "' is " + std::to_string(fw) + "x" + std::to_string(fh) +
                           " but its camera in '" + model.cameras_file + "' is " +
                           std::to_string(full_cam.width) + "x" + std::to_string(full_cam.height));
        }
        to_make.push_back(ds.views_.size());
      }
      const float s = 1.0f / static_cast<float>(N);
      v.camera.fx *= s;
      v.camera.fy *= s;
      v.camera.cx *= s;
      v.camera.cy *= s;
      v.camera.width = w;
      v.camera.height = h;
    }
    ds.source_paths_.push_back(full_path);
    ds.lenses_.push_back(lens);
    ds.views_.push_back(std::move(v));
  }

  // Where missing reduced files go: images_N if we may write there, else a per-capture user cache.
  if (!to_make.empty()) {
    fs::path target = reduced_dir;
    if (!writable_dir(target)) {
      const std::string key = fs::weakly_canonical(images_dir, ec).string() + "#" + std::to_string(N);
      target = user_cache_root() / "gsscale" / "images" / fnv1a_hex(key);
      if (!writable_dir(target)) {
        throw InputError("dataset '" + dir + "': cannot write reduced images to '" + reduced_dir.string() +
                         "' nor to '" + target.string() + "'");
      }
    }
    ds.cache_dir_ = target.string();
    for (size_t i : to_make) {
      View& v = ds.views_[i];
      const fs::path p = target / v.name;
      v.image_path = p.string();
      // A stale cache entry of the wrong size (other rounding, older run) is remade, not trusted.
      if (is_file(p)) {
        bool ok = false;
        try {
          const auto [w, h] = image_size(p.string());
          ok = w == v.camera.width && h == v.camera.height;
        } catch (const InputError&) {
        }
        if (!ok) fs::remove(p, ec);
      }
    }
  } else if (N > 1) {
    ds.cache_dir_ = reduced_dir.string();
  }

  // Split by sorted name (the model's images are sorted by name already; sort again to not depend on it).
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
    const bool test = options.test_every > 0 && i % static_cast<size_t>(options.test_every) == 0;
    ds.views_[i].test = test;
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

  ds.points_.xyz.reserve(model.points.size());
  ds.points_.rgb.reserve(model.points.size());
  for (const ColmapPoint& p : model.points) {
    ds.points_.xyz.push_back({static_cast<float>(p.xyz[0]), static_cast<float>(p.xyz[1]), static_cast<float>(p.xyz[2])});
    ds.points_.rgb.push_back({p.rgb[0], p.rgb[1], p.rgb[2]});
  }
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

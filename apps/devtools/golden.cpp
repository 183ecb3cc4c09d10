#include "devtools/golden.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "devtools/kernels.h"
#include "gsscale/camera.h"
#include "gsscale/errors.h"
#include "gsscale/gaussians.h"
#include "render/renderer.h"
#include "render/sh.h"
#include "render/sort.h"

namespace gss {
namespace {

// World-frame covariances [N, 3, 3] (cl/devtools/covariance.cl; the projection computes them on the fly).
Buffer covariance_fwd(Context& ctx, const GaussianBuffers& g) {
  Buffer covars(ctx, "covariances", size_t(g.n) * 9 * sizeof(float));
  if (g.n == 0) return covars;
  cl_kernel k = ctx.impl().kernel("devtools/covariance.cl", "covariance_fwd");
  set_kernel_args(k, g.quats->mem(), g.log_scales->mem(), cl_uint(g.n), covars.mem());
  const size_t global = g.n;
  enqueue_kernel(ctx.compute_queue(), k, "covariance_fwd", 1, &global, nullptr);
  return covars;
}

const std::set<std::string> kComputedRoles = {"output", "output/2D-input", "gradient"};

const std::set<std::string> kProjectionOutputs = {
    "covars3d",   "campos",          "radii",          "valid",           "means2d",
    "depths",     "conics",          "colors",         "tiles_per_gauss", "grad_means",
    "grad_quats", "grad_log_scales", "grad_sh_coeffs", "opacities_2d",    "grad_opacity_logits"};
const std::set<std::string> kRasterOutputs = {
    "covars3d",      "campos",         "radii",        "valid",       "means2d",         "depths",
    "conics",        "colors",         "opacities_2d", "depth_order", "tiles_per_gauss", "isect_ids",
    "flatten_ids",   "isect_offsets",  "render",       "alpha",       "grad_means2d",    "grad_conics",
    "grad_colors",   "grad_opacities", "grad_means",   "grad_quats",  "grad_log_scales", "grad_opacity_logits",
    "grad_sh_coeffs"};

[[noreturn]] void fail(const GoldenManifest& m, const std::string& what) {
  throw InputError("golden set " + m.dir + ": " + what);
}

size_t product(const std::vector<size_t>& shape) {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  return n;
}

template <typename T>
NpyArray make_array(const char* dtype, const std::vector<size_t>& shape, const std::vector<T>& values) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = shape;
  a.bytes.resize(values.size() * sizeof(T));
  if (!values.empty()) std::memcpy(a.bytes.data(), values.data(), a.bytes.size());
  return a;
}

// Host-side accumulation of values produced per camera, written in the manifest's shape at the end.
struct Accumulator {
  std::vector<double> values;
  void add_at(size_t offset, const std::vector<float>& v) {
    if (values.size() < offset + v.size()) values.resize(offset + v.size(), 0.0);
    for (size_t i = 0; i < v.size(); ++i) values[offset + i] += v[i];
  }
};

class GoldenRun {
 public:
  GoldenRun(Context& ctx, const GoldenManifest& m) : ctx_(ctx), m_(m) {}

  std::map<std::string, NpyArray> run() {
    load_inputs();
    for (size_t c = 0; c < cameras_.size(); ++c) run_camera(c);
    return finish();
  }

 private:
  NpyArray input(const std::string& name, bool required = true) {
    const GoldenEntry* e = m_.find(name);
    if (!e) {
      if (required) fail(m_, "the manifest lists no input array '" + name + "'");
      return {};
    }
    return read_npy((std::filesystem::path(m_.dir) / e->file).string());
  }

  void load_inputs() {
    const NpyArray means = input("means"), quats = input("quats"), log_scales = input("log_scales"),
                   sh = input("sh_coeffs"), viewmats = input("viewmats"), Ks = input("Ks"), wh = input("image_wh");
    n_ = means.shape.empty() ? 0 : means.shape[0];
    if (means.shape != std::vector<size_t>{n_, 3}) fail(m_, "means must be [N, 3]");
    if (quats.shape != std::vector<size_t>{n_, 4}) fail(m_, "quats must be [N, 4]");
    if (log_scales.shape != std::vector<size_t>{n_, 3}) fail(m_, "log_scales must be [N, 3]");
    if (sh.shape.size() != 3 || sh.shape[0] != n_ || sh.shape[2] != 3) fail(m_, "sh_coeffs must be [N, K, 3]");
    K_ = static_cast<int>(sh.shape[1]);
    degree_ = static_cast<int>(std::lround(std::sqrt(double(K_)))) - 1;
    if (degree_ < 0 || degree_ > 3 || sh_coeff_count(degree_) != K_)
      fail(m_, "sh_coeffs has K = " + std::to_string(K_) + " coefficients; expected 1, 4, 9 or 16");
    GaussianSet g;
    g.sh_degree = degree_;
    g.means = means.to_float();
    g.quats = quats.to_float();
    g.log_scales = log_scales.to_float();
    g.sh_coeffs = sh.to_float();
    const NpyArray logits = input("opacity_logits", false);
    g.opacity_logits = logits.bytes.empty() ? std::vector<float>(n_, 0.f) : logits.to_float();
    if (g.opacity_logits.size() != n_) fail(m_, "opacity_logits must be [N]");
    scene_ = upload_scene_buffers(ctx_, g);

    const size_t C = viewmats.shape.empty() ? 0 : viewmats.shape[0];
    if (viewmats.shape != std::vector<size_t>{C, 4, 4}) fail(m_, "viewmats must be [C, 4, 4]");
    if (Ks.shape != std::vector<size_t>{C, 3, 3}) fail(m_, "Ks must be [C, 3, 3] like viewmats");
    const std::vector<int64_t> size = wh.to_int64();
    if (size.size() != 2 || size[0] <= 0 || size[1] <= 0) fail(m_, "image_wh must hold a positive (width, height)");
    const std::vector<float> V = viewmats.to_float(), Kf = Ks.to_float();
    for (size_t c = 0; c < C; ++c) {
      Camera cam;
      for (int i = 0; i < 16; ++i) cam.viewmat[i] = V[16 * c + i];
      cam.fx = Kf[9 * c + 0];
      cam.cx = Kf[9 * c + 2];
      cam.fy = Kf[9 * c + 4];
      cam.cy = Kf[9 * c + 5];
      cam.width = static_cast<int>(size[0]);
      cam.height = static_cast<int>(size[1]);
      cameras_.push_back(cam);
    }
    const NpyArray bg = input("background", false);
    if (!bg.bytes.empty()) {
      const std::vector<float> b = bg.to_float();
      if (b.size() != 3) fail(m_, "background must hold 3 values");
      settings_.background = {b[0], b[1], b[2]};
    }
    settings_.sh_degree = degree_;
    settings_.tile_culling = TileCulling::radius_box;  // the sets record gsplat's intersection lists
  }

  std::vector<float> cotangent(const std::string& name, size_t camera, size_t per_camera) {
    if (!cotangents_.count(name)) cotangents_[name] = input(name).to_float();
    const std::vector<float>& all = cotangents_[name];
    if (all.size() != per_camera * cameras_.size()) fail(m_, "cotangent " + name + " has an unexpected size");
    return std::vector<float>(all.begin() + camera * per_camera, all.begin() + (camera + 1) * per_camera);
  }

  void run_camera(size_t c) {
    const Camera& cam = cameras_[c];
    const size_t n = n_, pixels = size_t(cam.width) * cam.height;
    const Frame f = render_forward(ctx_, scene_, cam, settings_);

    const std::vector<int> radii = f.projection.radii.download<int>(2 * n);
    out_["means2d"].add_at(c * 2 * n, f.projection.means2d.download<float>(2 * n));
    out_["depths"].add_at(c * n, f.projection.depths.download<float>(n));
    out_["conics"].add_at(c * 3 * n, f.projection.conics.download<float>(3 * n));
    out_["opacities_2d"].add_at(c * n, f.projection.opacities.download<float>(n));
    ints_["radii"].insert(ints_["radii"].end(), radii.begin(), radii.end());
    for (size_t i = 0; i < n; ++i) ints_["valid"].push_back(radii[2 * i] > 0 && radii[2 * i + 1] > 0);
    const std::vector<uint32_t> offsets = f.bins.offsets.download<uint32_t>(n + 1);
    for (size_t i = 0; i < n; ++i) ints_["tiles_per_gauss"].push_back(int(offsets[i + 1] - offsets[i]));
    const cl_float4 campos = camera_center_arg(cam);
    out_["campos"].add_at(c * 3, {campos.s[0], campos.s[1], campos.s[2]});

    // Colours: for every degree up to the scene's when the manifest asks for [D + 1, C, N, 3].
    const GoldenEntry* colors = m_.find("colors");
    const int degrees = colors && colors->shape.size() == 4 ? static_cast<int>(colors->shape[0]) : 0;
    if (degrees > 0) {
      for (int d = 0; d < degrees; ++d)
        out_["colors"].add_at(
            (size_t(d) * cameras_.size() + c) * 3 * n,
            sh_fwd(ctx_, scene_.means, scene_.sh_coeffs, n, K_, std::min(d, degree_), cam).download<float>(3 * n));
    } else {
      out_["colors"].add_at(c * 3 * n, f.colors.download<float>(3 * n));
    }

    // Tile intersections, as gsplat encodes them (camera id above the tile id; none for one camera).
    const std::vector<uint64_t> keys = f.bins.sorted_keys.download<uint64_t>(f.bins.n_isects);
    const std::vector<uint32_t> slots = f.bins.sorted_slots.download<uint32_t>(f.bins.n_isects);
    const std::vector<uint32_t> slot_gauss = f.bins.slot_gauss.download<uint32_t>(f.bins.n_isects);
    const std::vector<uint32_t> ranges =
        f.bins.tile_ranges.download<uint32_t>(2 * size_t(f.bins.tiles_x) * f.bins.tiles_y);
    int tile_bits = 0;
    while ((int64_t(1) << tile_bits) < int64_t(f.bins.tiles_x) * f.bins.tiles_y) ++tile_bits;
    for (size_t i = 0; i < keys.size(); ++i) {
      isect_ids_.push_back(int64_t(keys[i]) | (int64_t(c) << (32 + tile_bits)));
      ints_["flatten_ids"].push_back(int(slot_gauss[slots[i]] + c * n));
    }
    // gsplat's offset of tile t is the first intersection whose tile id is >= t (empty tiles included).
    size_t first = 0;
    for (size_t t = 0; t < ranges.size() / 2; ++t) {
      while (first < keys.size() && (keys[first] >> 32) < t) ++first;
      ints_["isect_offsets"].push_back(int(first + isect_base_));
    }
    isect_base_ += f.bins.n_isects;
    depth_order(f, n);

    out_["render"].add_at(c * 3 * pixels, download_render(f));
    out_["alpha"].add_at(c * pixels, f.image.alphas.download<float>(pixels));

    if (m_.kind == "raster") {
      const Buffer v_render = make_buffer(ctx_, "golden", cotangent("cot_render", c, 3 * pixels));
      const Buffer v_alpha = make_buffer(ctx_, "golden", cotangent("cot_alpha", c, pixels));
      const SceneGrads g = render_backward(ctx_, scene_, f, v_render, &v_alpha);
      add_scene_grads(g.geometry, g.v_sh_coeffs);
      out_["grad_means2d"].add_at(c * 2 * n, g.raster.v_means2d.download<float>(2 * n));
      out_["grad_conics"].add_at(c * 3 * n, g.raster.v_conics.download<float>(3 * n));
      out_["grad_colors"].add_at(c * 3 * n, g.raster.v_colors.download<float>(3 * n));
      out_["grad_opacities"].add_at(c * n, g.raster.v_opacities.download<float>(n));
    } else {
      // The projection VJP: cotangents on means2d, conics, depths and the top-degree colours.
      const Buffer v_means2d = make_buffer(ctx_, "golden", cotangent("cot_means2d", c, 2 * n));
      const Buffer v_conics = make_buffer(ctx_, "golden", cotangent("cot_conics", c, 3 * n));
      const Buffer v_depths = make_buffer(ctx_, "golden", cotangent("cot_depths", c, n));
      const Buffer v_colors = make_buffer(ctx_, "golden", cotangent("cot_colors", c, 3 * n));
      ProjectGrads pg = project_bwd(ctx_, scene_.geometry(), f.projection, cam, settings_.projection, v_means2d,
                                    v_conics, &v_depths, nullptr);
      const Buffer v_sh =
          sh_bwd(ctx_, scene_.means, scene_.sh_coeffs, f.projection.radii, n, K_, degree_, cam, v_colors, pg.v_means);
      add_scene_grads(pg, v_sh);
    }
  }

  void add_scene_grads(const ProjectGrads& g, const Buffer& v_sh) {
    out_["grad_means"].add_at(0, g.v_means.download<float>(3 * n_));
    out_["grad_quats"].add_at(0, g.v_quats.download<float>(4 * n_));
    out_["grad_log_scales"].add_at(0, g.v_log_scales.download<float>(3 * n_));
    out_["grad_opacity_logits"].add_at(0, g.v_opacity_logits.download<float>(n_));
    out_["grad_sh_coeffs"].add_at(0, v_sh.download<float>(3 * n_ * K_));
  }

  // Visible Gaussians by depth, ties by index: a stable device sort on the float depth bits.
  void depth_order(const Frame& f, size_t n) {
    const std::vector<int> radii = f.projection.radii.download<int>(2 * n);
    const std::vector<float> depths = f.projection.depths.download<float>(n);
    std::vector<uint64_t> keys;
    std::vector<uint32_t> ids;
    for (size_t i = 0; i < n; ++i)
      if (radii[2 * i] > 0 && radii[2 * i + 1] > 0) {
        uint32_t bits;
        std::memcpy(&bits, &depths[i], 4);
        keys.push_back(bits);
        ids.push_back(uint32_t(i));
      }
    Buffer k = make_buffer(ctx_, "golden", keys), v = make_buffer(ctx_, "golden", ids);
    radix_sort(ctx_, k, v, keys.size(), 32);
    const std::vector<uint32_t> sorted = v.download<uint32_t>(ids.size());
    ints_["depth_order"].insert(ints_["depth_order"].end(), sorted.begin(), sorted.end());
  }

  std::map<std::string, NpyArray> finish() {
    // covars3d does not depend on the camera
    out_["covars3d"].add_at(0, covariance_fwd(ctx_, scene_.geometry()).download<float>(9 * n_));
    std::map<std::string, NpyArray> result;
    for (const GoldenEntry& e : m_.arrays) {
      if (!kComputedRoles.count(e.role)) continue;
      const size_t count = product(e.shape);
      auto size_error = [&](size_t got) {
        fail(m_, "array '" + e.name + "' has " + std::to_string(count) + " elements in the manifest but " +
                     std::to_string(got) + " were computed");
      };
      if (e.name == "isect_ids") {
        if (isect_ids_.size() != count) size_error(isect_ids_.size());
        result[e.name] = make_array("<i8", e.shape, isect_ids_);
      } else if (ints_.count(e.name)) {
        if (ints_[e.name].size() != count) size_error(ints_[e.name].size());
        result[e.name] = make_array("<i4", e.shape, ints_[e.name]);
      } else if (out_.count(e.name)) {
        const std::vector<double>& v = out_[e.name].values;
        if (v.size() != count) size_error(v.size());
        // Float64 where the sums over cameras were formed in double, float32 otherwise.
        result[e.name] = make_array("<f8", e.shape, v);
      } else {
        fail(m_, "cannot compute required array '" + e.name + "' (role " + e.role + ")");
      }
    }
    return result;
  }

  Context& ctx_;
  const GoldenManifest& m_;
  size_t n_ = 0;
  int K_ = 1, degree_ = 0;
  SceneBuffers scene_;
  std::vector<Camera> cameras_;
  RenderSettings settings_;
  std::map<std::string, std::vector<float>> cotangents_;
  std::map<std::string, Accumulator> out_;
  std::map<std::string, std::vector<int>> ints_;
  std::vector<int64_t> isect_ids_;
  uint32_t isect_base_ = 0;
};

}  // namespace

const GoldenEntry* GoldenManifest::find(const std::string& name) const {
  for (const GoldenEntry& e : arrays)
    if (e.name == name) return &e;
  return nullptr;
}

GoldenManifest read_golden_manifest(const std::string& dir) {
  GoldenManifest m;
  m.dir = dir;
  const std::filesystem::path path = std::filesystem::path(dir) / "manifest.json";
  std::ifstream in(path);
  if (!in) throw InputError("golden set " + dir + ": cannot open " + path.string());
  nlohmann::json j;
  try {
    in >> j;
    for (const auto& a : j.at("arrays")) {
      GoldenEntry e;
      e.name = a.at("name").get<std::string>();
      e.file = a.value("file", e.name + ".npy");
      e.dtype = a.value("dtype", "");
      e.role = a.value("role", "");
      for (const auto& d : a.at("shape")) e.shape.push_back(d.get<size_t>());
      m.arrays.push_back(e);
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError("golden set " + dir + ": malformed manifest.json: " + e.what());
  }
  const bool raster = m.find("cot_render") != nullptr, projection = m.find("cot_means2d") != nullptr;
  if (raster == projection)
    fail(m, "cannot tell the kind of set: expected cotangents cot_render (raster) or cot_means2d (projection)");
  m.kind = raster ? "raster" : "projection";
  const std::set<std::string>& known = raster ? kRasterOutputs : kProjectionOutputs;
  for (const GoldenEntry& e : m.arrays)
    if (kComputedRoles.count(e.role) && !known.count(e.name))
      fail(m, "cannot compute required array '" + e.name + "' (role " + e.role + ") of a " + m.kind + " set");
  return m;
}

std::map<std::string, NpyArray> compute_golden(Context& ctx, const GoldenManifest& manifest) {
  devtools::register_kernels();
  return GoldenRun(ctx, manifest).run();
}

}  // namespace gss

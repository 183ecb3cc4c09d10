#include "bench_offload_scene.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <vector>

#include "core/colmap_write.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"

namespace gss::bench {
namespace {

// SplitMix64: every point's coordinates come from a hash of (seed, index), so generation can run in
// parallel and stay deterministic.
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

struct Rng {
  uint64_t s;
  double next() { return double((s = mix(s)) >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
};

struct Building {
  double x0, y0, x1, y1, h;
  std::array<double, 3> roof;
};

// A surface points are drawn from: 0 ground, 1 roof, 2..5 walls (x0, x1, y0, y1) of building b.
struct Surface {
  int kind;
  int b;
  double area;
};

std::array<double, 3> ground_colour(double x, double y) {
  // Roads (grey) along the block grid, grass/pavement patches in between, some low-frequency variation.
  const double s = 0.5 + 0.25 * std::sin(x * 0.07) * std::cos(y * 0.05) + 0.1 * std::sin((x + y) * 0.9);
  return {0.30 + 0.25 * s, 0.38 + 0.25 * s, 0.25 + 0.15 * s};
}

struct Cam {
  double R[9];  // world-to-camera, row-major (rows: right, down, forward)
  double t[3];
  double c[3];
};

void rot_to_quat(const double* R, double* q) {  // (w, x, y, z)
  const double tr = R[0] + R[4] + R[8];
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    q[0] = 0.25 * s, q[1] = (R[7] - R[5]) / s, q[2] = (R[2] - R[6]) / s, q[3] = (R[3] - R[1]) / s;
  } else if (R[0] > R[4] && R[0] > R[8]) {
    const double s = std::sqrt(1.0 + R[0] - R[4] - R[8]) * 2;
    q[0] = (R[7] - R[5]) / s, q[1] = 0.25 * s, q[2] = (R[1] + R[3]) / s, q[3] = (R[2] + R[6]) / s;
  } else if (R[4] > R[8]) {
    const double s = std::sqrt(1.0 + R[4] - R[0] - R[8]) * 2;
    q[0] = (R[2] - R[6]) / s, q[1] = (R[1] + R[3]) / s, q[2] = 0.25 * s, q[3] = (R[5] + R[7]) / s;
  } else {
    const double s = std::sqrt(1.0 + R[8] - R[0] - R[4]) * 2;
    q[0] = (R[3] - R[1]) / s, q[1] = (R[2] + R[6]) / s, q[2] = (R[5] + R[7]) / s, q[3] = 0.25 * s;
  }
}

}  // namespace

CitySceneInfo write_city_scene(const std::string& dir, const CitySceneOptions& o) {
  namespace fs = std::filesystem;
  const auto t0 = std::chrono::steady_clock::now();
  if (o.points == 0 || o.width <= 0 || o.height <= 0 || o.grid <= 0) throw InputError("bad city scene options");
  const double E = o.extent, half = E / 2;

  // Buildings: one per block of a regular street grid, random footprint and height.
  const double pitch = 25;
  const int blocks = std::max(1, int(E / pitch));
  std::vector<Building> buildings;
  Rng brng{o.seed * 7919ull + 1};
  for (int i = 0; i < blocks; ++i) {
    for (int j = 0; j < blocks; ++j) {
      const double cx = -half + (i + 0.5) * pitch, cy = -half + (j + 0.5) * pitch;
      const double w = 8 + 10 * brng.next(), d = 8 + 10 * brng.next();
      const double h = 6 + 39 * brng.next() * brng.next();
      buildings.push_back({cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2, h,
                           {0.3 + 0.6 * brng.next(), 0.3 + 0.5 * brng.next(), 0.3 + 0.4 * brng.next()}});
    }
  }
  std::vector<Surface> surfaces;
  double footprint = 0;
  for (int b = 0; b < int(buildings.size()); ++b) {
    const Building& B = buildings[b];
    const double w = B.x1 - B.x0, d = B.y1 - B.y0;
    footprint += w * d;
    surfaces.push_back({1, b, w * d});
    surfaces.push_back({2, b, d * B.h});
    surfaces.push_back({3, b, d * B.h});
    surfaces.push_back({4, b, w * B.h});
    surfaces.push_back({5, b, w * B.h});
  }
  surfaces.insert(surfaces.begin(), Surface{0, -1, E * E - footprint});
  std::vector<double> cdf(surfaces.size());
  double total = 0;
  for (size_t s = 0; s < surfaces.size(); ++s) cdf[s] = (total += surfaces[s].area);

  // The points, with colours.
  const size_t n = o.points;
  std::vector<std::array<double, 3>> xyz(n);
  std::vector<std::array<uint8_t, 3>> rgb(n);
  auto to_u8 = [](double v) { return uint8_t(std::clamp(v, 0.0, 1.0) * 255.0 + 0.5); };
#pragma omp parallel for schedule(static)
  for (long long ii = 0; ii < (long long)n; ++ii) {
    const size_t i = size_t(ii);
    Rng r{mix(uint64_t(o.seed) << 40 ^ i)};
    const size_t s = std::min(size_t(std::upper_bound(cdf.begin(), cdf.end(), r.next() * total) - cdf.begin()),
                              surfaces.size() - 1);
    const Surface& S = surfaces[s];
    std::array<double, 3> p{}, c{};
    if (S.kind == 0) {
      // Ground outside the footprints (rejection; footprints cover well under half the area).
      for (;;) {
        p = {-half + E * r.next(), -half + E * r.next(), 0.0};
        const int bi = std::clamp(int((p[0] + half) / pitch), 0, blocks - 1);
        const int bj = std::clamp(int((p[1] + half) / pitch), 0, blocks - 1);
        const Building& B = buildings[size_t(bi) * blocks + bj];
        if (!(p[0] > B.x0 && p[0] < B.x1 && p[1] > B.y0 && p[1] < B.y1)) break;
      }
      c = ground_colour(p[0], p[1]);
    } else {
      const Building& B = buildings[S.b];
      const double u = r.next(), v = r.next();
      if (S.kind == 1) {
        p = {B.x0 + u * (B.x1 - B.x0), B.y0 + v * (B.y1 - B.y0), B.h};
        c = B.roof;
      } else {
        const double z = v * B.h;
        if (S.kind == 2 || S.kind == 3) p = {S.kind == 2 ? B.x0 : B.x1, B.y0 + u * (B.y1 - B.y0), z};
        else p = {B.x0 + u * (B.x1 - B.x0), S.kind == 4 ? B.y0 : B.y1, z};
        // Walls: darker roof colour with bright window bands every 3 units of height.
        const bool window = std::fmod(z, 3.0) > 1.6 && std::fmod(u * 40, 2.0) > 0.8;
        for (int k = 0; k < 3; ++k) c[k] = window ? 0.75 + 0.1 * k : 0.55 * B.roof[k];
      }
    }
    xyz[i] = p;
    rgb[i] = {to_u8(c[0]), to_u8(c[1]), to_u8(c[2])};
  }

  // Cameras on a grid above the city, tilted from nadir, headings rotating by 90 degrees.
  const double fx = 0.5 * o.width / std::tan(0.5 * o.hfov_deg * M_PI / 180), fy = fx;
  const double cxp = 0.5 * o.width, cyp = 0.5 * o.height;
  const double tilt = o.tilt_deg * M_PI / 180;
  std::vector<Cam> cams;
  for (int i = 0; i < o.grid; ++i) {
    for (int j = 0; j < o.grid; ++j) {
      Cam c{};
      c.c[0] = -half + (i + 0.5) * E / o.grid;
      c.c[1] = -half + (j + 0.5) * E / o.grid;
      c.c[2] = o.altitude;
      const double h = (M_PI / 2) * ((i * o.grid + j) % 4) + M_PI / 4;
      const double u[3] = {std::cos(h), std::sin(h), 0};
      const double f[3] = {std::sin(tilt) * u[0], std::sin(tilt) * u[1], -std::cos(tilt)};
      const double rt[3] = {std::sin(h), -std::cos(h), 0};
      const double d[3] = {f[1] * rt[2] - f[2] * rt[1], f[2] * rt[0] - f[0] * rt[2], f[0] * rt[1] - f[1] * rt[0]};
      for (int k = 0; k < 3; ++k) c.R[k] = rt[k], c.R[3 + k] = d[k], c.R[6 + k] = f[k];
      for (int r = 0; r < 3; ++r) c.t[r] = -(c.R[3 * r] * c.c[0] + c.R[3 * r + 1] * c.c[1] + c.R[3 * r + 2] * c.c[2]);
      cams.push_back(c);
    }
  }

  // Targets: z-buffered splats of the points (radius from the depth), sky-grey where nothing lands.
  fs::create_directories(fs::path(dir) / "images");
  fs::create_directories(fs::path(dir) / "sparse");
  const int W = o.width, H = o.height;
  std::vector<double> fraction(cams.size());
  std::vector<std::string> names(cams.size());
#pragma omp parallel for schedule(dynamic)
  for (int ci = 0; ci < int(cams.size()); ++ci) {
    const Cam& c = cams[size_t(ci)];
    std::vector<float> depth(size_t(W) * H, std::numeric_limits<float>::infinity());
    Image img;
    img.width = W, img.height = H, img.channels = 3;
    img.pixels.assign(size_t(W) * H * 3, 0.6f);
    size_t inside = 0;
    for (size_t i = 0; i < n; ++i) {
      const auto& p = xyz[i];
      const double z = c.R[6] * p[0] + c.R[7] * p[1] + c.R[8] * p[2] + c.t[2];
      if (z < 0.2) continue;
      const double x = c.R[0] * p[0] + c.R[1] * p[1] + c.R[2] * p[2] + c.t[0];
      const double y = c.R[3] * p[0] + c.R[4] * p[1] + c.R[5] * p[2] + c.t[1];
      const double px = fx * x / z + cxp, py = fy * y / z + cyp;
      if (!(px >= 0 && px < W && py >= 0 && py < H)) continue;
      ++inside;
      const int rad = std::clamp(int(0.6 * fx / z + 0.5), 1, 4);
      const int x0 = int(px), y0 = int(py);
      for (int yy = std::max(0, y0 - rad / 2); yy <= std::min(H - 1, y0 + (rad - 1) / 2 + 1); ++yy) {
        for (int xx = std::max(0, x0 - rad / 2); xx <= std::min(W - 1, x0 + (rad - 1) / 2 + 1); ++xx) {
          const size_t k = size_t(yy) * W + xx;
          if (float(z) < depth[k]) {
            depth[k] = float(z);
            for (int ch = 0; ch < 3; ++ch) img.pixels[k * 3 + ch] = rgb[i][ch] / 255.f;
          }
        }
      }
    }
    fraction[size_t(ci)] = double(inside) / double(n);
    char name[32];
    std::snprintf(name, sizeof name, "view_%03d.png", ci);
    names[size_t(ci)] = name;
    write_image((fs::path(dir) / "images" / name).string(), img);
  }

  ColmapModel model;
  ColmapCamera cam;
  cam.id = 1;
  cam.model = "PINHOLE";
  cam.model_id = 1;
  cam.width = W, cam.height = H;
  cam.params = {fx, fy, cxp, cyp};
  model.cameras[1] = cam;
  for (size_t ci = 0; ci < cams.size(); ++ci) {
    ColmapImage im;
    im.id = uint32_t(ci + 1);
    rot_to_quat(cams[ci].R, im.qvec);
    for (int k = 0; k < 3; ++k) im.tvec[k] = cams[ci].t[k];
    im.camera_id = 1;
    im.name = names[ci];
    model.images.push_back(im);
  }
  model.points.resize(n);
  for (size_t i = 0; i < n; ++i) {
    ColmapPoint& p = model.points[i];
    p.id = i + 1;
    for (int k = 0; k < 3; ++k) p.xyz[k] = xyz[i][k], p.rgb[k] = rgb[i][k];
    p.error = 0.5;  // no tracks: the trainer only needs positions and colours
  }
  write_colmap_model(model, (fs::path(dir) / "sparse" / "0").string());

  CitySceneInfo info;
  info.points = n;
  info.views = int(cams.size());
  double sum = 0;
  info.min_projected_fraction = 1, info.max_projected_fraction = 0;
  for (double f : fraction) {
    sum += f;
    info.min_projected_fraction = std::min(info.min_projected_fraction, f);
    info.max_projected_fraction = std::max(info.max_projected_fraction, f);
  }
  info.mean_projected_fraction = sum / double(fraction.size());
  info.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return info;
}

}  // namespace gss::bench

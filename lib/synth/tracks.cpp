#include "synth/tracks.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "synth/rng.h"

namespace gss::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr size_t kChunk = 256;  // points per occlusion stream

struct SurfacePoint {
  Vec3 pos, normal;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Area-weighted samples over all triangles (sequential: the draw order fixes the result for a seed).
std::vector<SurfacePoint> sample_surface(const Mesh& m, size_t count, uint64_t seed) {
  std::vector<double> cdf(m.triangle_count());
  double total = 0;
  for (size_t t = 0; t < cdf.size(); ++t) cdf[t] = total += m.triangle_area(t);
  std::vector<SurfacePoint> pts(count);
  Rng r(hash_of(seed, 404));
  for (size_t i = 0; i < count; ++i) {
    const double pick = r.uniform() * total;
    const size_t t = std::min(size_t(std::upper_bound(cdf.begin(), cdf.end(), pick) - cdf.begin()), cdf.size() - 1);
    double a = r.uniform(), b = r.uniform();
    if (a + b > 1) a = 1 - a, b = 1 - b;
    const uint32_t* tri = &m.indices[3 * t];
    const Vec3 p0 = m.vertex(tri[0]), p1 = m.vertex(tri[1]), p2 = m.vertex(tri[2]);
    pts[i].pos = p0 + (p1 - p0) * a + (p2 - p0) * b;
    pts[i].normal = normalize(m.normal(tri[0]) * (1 - a - b) + m.normal(tri[1]) * a + m.normal(tri[2]) * b);
  }
  return pts;
}

// Small random rotation (angle in radians) and centre shift applied to a pose, for pose noise.
Pose perturb(const Pose& p, double angle, double shift, Rng& r) {
  const Vec3 axis = normalize(Vec3{r.normal(), r.normal(), r.normal()});
  const double a = angle * r.normal();
  const double q[4] = {std::cos(a / 2), axis.x * std::sin(a / 2), axis.y * std::sin(a / 2), axis.z * std::sin(a / 2)};
  double dR[9];
  quaternion_to_rotation(q, dR);
  Pose out;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      out.R[3 * i + j] = dR[3 * i] * p.R[j] + dR[3 * i + 1] * p.R[3 + j] + dR[3 * i + 2] * p.R[6 + j];
    }
  }
  const Vec3 c = p.centre() + Vec3{r.normal(), r.normal(), r.normal()} * shift;
  for (int i = 0; i < 3; ++i) out.t[i] = -(out.R[3 * i] * c.x + out.R[3 * i + 1] * c.y + out.R[3 * i + 2] * c.z);
  return out;
}

}  // namespace

ColmapModel build_model(const Scene& scene, const Tracer& tracer, const Intrinsics& k, const std::vector<Pose>& poses,
                        const std::vector<std::string>& names, const std::vector<ViewImage>& images,
                        const EffectSet& effects, uint64_t seed, CaptureStats* stats, TrackSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<SurfacePoint> pts = sample_surface(scene.mesh, scene.surface_points, seed);
  const size_t n = pts.size();
  const double eps = 1e-4 * scene.scale;

  // obs[v] lists (point index, x, y) in point order, so the 2D points of an image are sorted by point.
  struct Obs {
    uint32_t point;
    double x, y;
  };
  std::vector<std::vector<Obs>> obs(poses.size());
  uint64_t rays = 0;
  std::vector<uint8_t> seen(n);
  std::vector<double> xs(n), ys(n);
  for (size_t v = 0; v < poses.size(); ++v) {
    const Pose& pose = poses[v];
    const Vec3 eye = pose.centre();
    // Chunks of points: project, cull to the frustum and front faces, then one occlusion stream per chunk.
    const size_t chunks = (n + kChunk - 1) / kChunk;
#pragma omp parallel for schedule(dynamic, 4) reduction(+ : rays)
    for (size_t ch = 0; ch < chunks; ++ch) {
      std::vector<RTCRay> batch;
      std::vector<size_t> owner;
      for (size_t i = ch * kChunk; i < std::min(n, (ch + 1) * kChunk); ++i) {
        seen[i] = 0;
        const Vec3 c = pose.to_camera(pts[i].pos);
        if (c.z <= 1e-6) continue;
        const double x = k.fx * c.x / c.z + k.cx, y = k.fy * c.y / c.z + k.cy;
        // Half a pixel inside the border, so every observation lies on a real pixel.
        if (!(x >= 0.5 && x <= k.width - 0.5 && y >= 0.5 && y <= k.height - 0.5)) continue;
        const Vec3 to_eye = eye - pts[i].pos;
        const double dist = length(to_eye);
        const Vec3 d = to_eye * (1 / dist);
        if (dot(pts[i].normal, d) < 0.1) continue;  // back-facing or grazing: a detector would not find it
        batch.push_back(make_ray(pts[i].pos + pts[i].normal * eps, d, 0, dist - 2 * eps));
        owner.push_back(i);
        xs[i] = x;
        ys[i] = y;
      }
      tracer.occluded(batch.data(), batch.size(), false);
      rays += batch.size();
      for (size_t j = 0; j < batch.size(); ++j) seen[owner[j]] = is_blocked(batch[j]) ? 0 : 1;
    }
    for (size_t i = 0; i < n; ++i) {
      if (seen[i]) obs[v].push_back({uint32_t(i), xs[i], ys[i]});
    }
  }

  // Keep points seen by two or more views (what SfM could triangulate); ids 1.. in sampling order.
  std::vector<uint32_t> views_of(n, 0);
  for (const auto& list : obs) {
    for (const Obs& o : list) ++views_of[o.point];
  }
  std::vector<int64_t> id_of(n, -1);
  ColmapModel model;
  for (size_t i = 0; i < n; ++i) {
    if (views_of[i] < 2) continue;
    id_of[i] = int64_t(model.points.size()) + 1;
    ColmapPoint p;
    p.id = uint64_t(id_of[i]);
    p.xyz[0] = pts[i].pos.x, p.xyz[1] = pts[i].pos.y, p.xyz[2] = pts[i].pos.z;
    model.points.push_back(p);
  }

  ColmapCamera cam;
  cam.id = 1;
  cam.model = "PINHOLE";
  cam.model_id = 1;
  cam.width = k.width;
  cam.height = k.height;
  cam.params = {k.fx, k.fy, k.cx, k.cy};
  model.cameras[1] = cam;

  // Images, tracks and colours (the mean of the observed pixels, as SfM would see them).
  std::vector<double> colour(model.points.size() * 3, 0.0);
  summary->visible_fraction_min = model.points.empty() ? 0 : 1;
  for (size_t v = 0; v < poses.size(); ++v) {
    ColmapImage im;
    im.id = uint32_t(v + 1);
    im.camera_id = 1;
    im.name = names[v];
    for (const Obs& o : obs[v]) {
      if (id_of[o.point] < 0) continue;
      const size_t pi = size_t(id_of[o.point] - 1);
      model.points[pi].track.emplace_back(im.id, uint32_t(im.xys.size()));
      im.xys.push_back({o.x, o.y});
      im.point3d_ids.push_back(id_of[o.point]);
      const size_t px = (size_t(o.y) * k.width + size_t(o.x)) * 3;
      for (int c = 0; c < 3; ++c) colour[pi * 3 + c] += images[v].rgb[px + c];
    }
    const double frac = model.points.empty() ? 0 : double(im.xys.size()) / double(model.points.size());
    summary->visible_fraction_mean += frac / double(poses.size());
    summary->visible_fraction_min = std::min(summary->visible_fraction_min, frac);
    summary->visible_fraction_max = std::max(summary->visible_fraction_max, frac);
    summary->observations += im.xys.size();
    model.images.push_back(std::move(im));
  }
  for (size_t i = 0; i < model.points.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      model.points[i].rgb[c] = uint8_t(std::lround(colour[i * 3 + c] / double(model.points[i].track.size())));
    }
  }
  stats->tracks.rays += rays;
  stats->tracks.seconds += seconds_since(t0);

  // What is written: exact poses and points, or perturbed ones to imitate SfM error. The 2D points stay
  // where the true geometry puts them, and `error` is the resulting reprojection RMS in pixels.
  std::vector<Pose> written = poses;
  if (effects.has(Effect::kPoseNoise)) {
    const auto tp = std::chrono::steady_clock::now();
    for (size_t v = 0; v < poses.size(); ++v) {
      Rng r(hash_of(seed, 505, v));
      written[v] = perturb(poses[v], 0.2 * kPi / 180, 0.002 * scene.scale, r);
    }
    stats->of(Effect::kPoseNoise).seconds += seconds_since(tp);
  }
  if (effects.has(Effect::kPointNoise)) {
    const auto tp = std::chrono::steady_clock::now();
    for (ColmapPoint& p : model.points) {
      Rng r(hash_of(seed, 606, p.id));
      for (double& c : p.xyz) c += r.normal() * 0.003 * scene.scale;
    }
    stats->of(Effect::kPointNoise).seconds += seconds_since(tp);
  }
  for (size_t v = 0; v < poses.size(); ++v) {
    rotation_to_quaternion(written[v].R, model.images[v].qvec);
    for (int i = 0; i < 3; ++i) model.images[v].tvec[i] = written[v].t[i];
  }
  for (ColmapPoint& p : model.points) {
    double sq = 0;
    for (const auto& [image_id, idx] : p.track) {
      const Vec3 c = written[image_id - 1].to_camera({p.xyz[0], p.xyz[1], p.xyz[2]});
      const auto& xy = model.images[image_id - 1].xys[idx];
      const double dx = k.fx * c.x / c.z + k.cx - xy[0], dy = k.fy * c.y / c.z + k.cy - xy[1];
      sq += dx * dx + dy * dy;
    }
    p.error = std::sqrt(sq / double(p.track.size()));
  }
  summary->sampled = n;
  summary->points = model.points.size();
  return model;
}

}  // namespace gss::synth

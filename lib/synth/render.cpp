#include "synth/render.h"

#include <algorithm>
#include <ctime>
#include <omp.h>
#include <cmath>
#include <vector>

#include "synth/rng.h"
#include "synth/shading.h"

namespace gss::synth {
namespace {

constexpr int kAoRays = 4;

// Random-stream salts, one per pass, so toggling one effect does not shift another's random numbers.
enum Salt : uint64_t { kJitter = 1, kAoSalt = 2, kBounce = 3, kNoiseSalt = 4, kExposureSalt = 5 };

struct Sample {
  bool hit = false;
  uint16_t material = 0;
  Vec3 dir;             // primary ray direction (unit)
  Vec3 pos, normal;     // normal faces the camera
  Vec3 albedo;
  Vec3 background;      // for misses
  double ao = 1, visibility = 1;
  Vec3 direct, specular, indirect;
};

double thread_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Passes are timed in CPU time of the thread that runs them (summed over threads, divided by the thread
// count at the end): on a shared machine, other processes then do not inflate an effect's cost.
class PassTimer {
 public:
  explicit PassTimer(PassCost* cost) : cost_(cost), t0_(thread_cpu_seconds()) {}
  ~PassTimer() { cost_->seconds += thread_cpu_seconds() - t0_; }

 private:
  PassCost* cost_;
  double t0_;
};

// One thread's costs: index kEffectCount is the base (camera rays and resolve).
using Costs = std::array<PassCost, kEffectCount + 1>;

// Cosine-weighted direction around n.
Vec3 cosine_direction(Vec3 n, Rng& r) {
  const double u1 = r.uniform(), u2 = r.uniform();
  const double rad = std::sqrt(u1), phi = 6.283185307179586 * u2;
  Vec3 t, b;
  basis(n, &t, &b);
  return normalize(t * (rad * std::cos(phi)) + b * (rad * std::sin(phi)) + n * std::sqrt(std::max(0.0, 1 - u1)));
}


// Renders row by row: one OpenMP region per view, each thread running every enabled pass over its row's
// samples in turn (no barrier between passes, so a pass that is off costs nothing and one that is on costs
// only its own work). A row is also the unit of Embree stream calls.
class ViewRenderer {
 public:
  ViewRenderer(const Scene& s, const Tracer& tr, const Intrinsics& k, const Pose& p, const EffectSet& fx,
               uint64_t seed, int view)
      : scene_(s), tracer_(tr), k_(k), pose_(p), fx_(fx), seed_(seed), view_(view) {
    spp_ = fx.has(Effect::kAa) ? fx.aa_samples : 1;
    eps_ = 1e-4 * s.scale;
    unlit_ = !fx.has(Effect::kDirect);
    eye_ = pose_.centre();
    if (fx.has(Effect::kExposure)) {
      Rng r(hash_of(seed_, kExposureSalt, uint64_t(view_)));
      gain_ = float(std::exp(r.uniform(std::log(0.7), std::log(1.4))));
    }
  }

  Image render(CaptureStats* stats) {
    Image img;
    img.width = k_.width;
    img.height = k_.height;
    img.channels = 3;
    img.pixels.assign(size_t(k_.width) * k_.height * 3, 0.f);
    const int threads = omp_get_max_threads();
    std::vector<Costs> costs(threads);
#pragma omp parallel num_threads(threads)
    {
      Costs& c = costs[omp_get_thread_num()];
      std::vector<Sample> samples(row_count());
#pragma omp for schedule(dynamic, 1)
      for (int y = 0; y < k_.height; ++y) render_row(y, samples.data(), &img.pixels[size_t(y) * k_.width * 3], &c);
    }
    // Wall-equivalent seconds: CPU seconds over all threads divided by the thread count.
    Costs sum{};
    for (const Costs& c : costs) {
      for (size_t i = 0; i < sum.size(); ++i) {
        sum[i].seconds += c[i].seconds / threads;
        sum[i].rays += c[i].rays;
      }
    }
    for (int e = 0; e < kEffectCount; ++e) {
      stats->effects[e].seconds += sum[e].seconds;
      stats->effects[e].rays += sum[e].rays;
    }
    // Antialiasing has no pass of its own: it multiplies the camera samples. Its cost is the share of the
    // base pass beyond one sample per pixel (the other passes also scale with the sample count).
    const PassCost& base = sum[kEffectCount];
    const double extra = double(spp_ - 1) / spp_;
    stats->primary.seconds += base.seconds * (1 - extra);
    stats->primary.rays += base.rays / spp_;
    if (spp_ > 1) {
      stats->of(Effect::kAa).seconds += base.seconds * extra;
      stats->of(Effect::kAa).rays += base.rays - base.rays / spp_;
    }
    return img;
  }

 private:
  size_t row_count() const { return size_t(k_.width) * spp_; }
  Vec3 ambient() const { return unlit_ ? Vec3{1, 1, 1} : scene_.ambient; }
  Vec3 miss_radiance(Vec3 d) const {
    if (!fx_.has(Effect::kSky)) return scene_.background;
    const Vec3* sun = scene_.light.point ? nullptr : &scene_.light.direction;
    return sky_radiance(d, sun);
  }

  void render_row(int y, Sample* s, float* out, Costs* c) {
    auto cost = [&](Effect e) { return &(*c)[static_cast<int>(e)]; };
    PassCost* base = &(*c)[kEffectCount];
    {
      PassTimer t(base);
      primary(y, s, base);
    }
    auto pass = [&](Effect e, bool run, auto&& body) {
      if (!run) return;
      PassTimer t(cost(e));
      body(cost(e));
    };
    pass(Effect::kTextures, fx_.has(Effect::kTextures), [&](PassCost*) { textures(s); });
    pass(Effect::kSky, fx_.has(Effect::kSky), [&](PassCost*) { sky(s); });
    pass(Effect::kDirect, !unlit_, [&](PassCost*) { direct(s); });
    pass(Effect::kShadows, !unlit_ && fx_.has(Effect::kShadows), [&](PassCost* pc) { shadows(s, pc); });
    pass(Effect::kAo, fx_.has(Effect::kAo), [&](PassCost* pc) { ambient_occlusion(y, s, pc); });
    pass(Effect::kIndirect, fx_.has(Effect::kIndirect), [&](PassCost* pc) { indirect(y, s, pc); });
    pass(Effect::kSpecular, fx_.has(Effect::kSpecular), [&](PassCost*) { specular(s); });
    {
      PassTimer t(base);
      resolve(s, out);
    }
    pass(Effect::kExposure, fx_.has(Effect::kExposure), [&](PassCost*) {
      for (int i = 0; i < k_.width * 3; ++i) out[i] *= gain_;
    });
    {
      PassTimer t(base);
      for (int i = 0; i < k_.width * 3; ++i) out[i] = std::pow(std::clamp(out[i], 0.f, 1.f), 1 / 2.2f);
    }
    pass(Effect::kNoise, fx_.has(Effect::kNoise), [&](PassCost*) {
      for (int x = 0; x < k_.width; ++x) {
        Rng r(hash_of(seed_, kNoiseSalt, uint64_t(view_), uint64_t(y) * k_.width + x));
        for (int ch = 0; ch < 3; ++ch) {
          float& v = out[x * 3 + ch];
          v = std::clamp(v + float(r.normal() * (0.004 + 0.02 * std::sqrt(v))), 0.f, 1.f);
        }
      }
    });
  }

  void primary(int y, Sample* out, PassCost* cost) {
    std::vector<RTCRayHit> rays(row_count());
    for (int x = 0; x < k_.width; ++x) {
      Rng rng(hash_of(seed_, kJitter, uint64_t(view_), uint64_t(y) * k_.width + x));
      for (int s = 0; s < spp_; ++s) {
        const double jx = spp_ > 1 ? rng.uniform() : 0.5, jy = spp_ > 1 ? rng.uniform() : 0.5;
        const Vec3 dc{(x + jx - k_.cx) / k_.fx, (y + jy - k_.cy) / k_.fy, 1.0};
        rays[size_t(x) * spp_ + s] = make_ray_hit(eye_, normalize(pose_.to_world_dir(dc)), 0, 1e30);
      }
    }
    tracer_.intersect(rays.data(), rays.size(), true);
    cost->rays += rays.size();
    const Mesh& m = scene_.mesh;
    for (size_t i = 0; i < rays.size(); ++i) {
      const RTCRayHit& rh = rays[i];
      Sample& s = out[i];
      s = Sample{};
      s.dir = {rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z};
      if (!is_hit(rh)) {
        s.background = scene_.background;
        continue;
      }
      s.hit = true;
      const uint32_t prim = rh.hit.primID;
      s.pos = eye_ + s.dir * double(rh.ray.tfar);
      const double u = rh.hit.u, v = rh.hit.v;
      const uint32_t* tri = &m.indices[3 * size_t(prim)];
      Vec3 n = normalize(m.normal(tri[0]) * (1 - u - v) + m.normal(tri[1]) * u + m.normal(tri[2]) * v);
      if (dot(n, s.dir) > 0) n = n * -1.0;  // seen from behind (thin parts): shade the visible side
      s.normal = n;
      s.material = m.material[prim];
      s.albedo = scene_.materials[s.material].albedo;
    }
  }

  void textures(Sample* s) {
    for (size_t i = 0; i < row_count(); ++i) {
      if (s[i].hit) s[i].albedo = textured_albedo(scene_.materials[s[i].material], s[i].pos, s[i].normal);
    }
  }

  void sky(Sample* s) {
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) s[i].background = miss_radiance(s[i].dir);
    }
  }

  void direct(Sample* s) {
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) continue;
      const LightSample l = light_at(scene_.light, s[i].pos);
      s[i].direct = l.radiance * std::max(0.0, dot(s[i].normal, l.to_light));
    }
  }

  void shadows(Sample* s, PassCost* cost) {
    std::vector<RTCRay> rays;
    std::vector<size_t> owner;
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) continue;
      const LightSample l = light_at(scene_.light, s[i].pos);
      if (dot(s[i].normal, l.to_light) <= 0) continue;  // facing away: dark already, no ray needed
      rays.push_back(make_ray(s[i].pos + s[i].normal * eps_, l.to_light, 0, std::min(l.distance, 1e30) - eps_));
      owner.push_back(i);
    }
    tracer_.occluded(rays.data(), rays.size(), true);
    cost->rays += rays.size();
    for (size_t j = 0; j < rays.size(); ++j) s[owner[j]].visibility = is_blocked(rays[j]) ? 0 : 1;
  }

  void ambient_occlusion(int y, Sample* s, PassCost* cost) {
    std::vector<RTCRay> rays;
    std::vector<size_t> owner;
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) continue;
      Rng rng(hash_of(seed_, kAoSalt, uint64_t(view_), uint64_t(y) * row_count() + i));
      for (int k = 0; k < kAoRays; ++k) {
        rays.push_back(make_ray(s[i].pos + s[i].normal * eps_, cosine_direction(s[i].normal, rng), 0,
                                scene_.ao_distance));
        owner.push_back(i);
      }
      s[i].ao = 0;
    }
    tracer_.occluded(rays.data(), rays.size(), false);
    cost->rays += rays.size();
    for (size_t j = 0; j < rays.size(); ++j) {
      if (!is_blocked(rays[j])) s[owner[j]].ao += 1.0 / kAoRays;
    }
  }

  // One cosine-weighted bounce: the radiance at the bounce point (its own direct light, with a shadow ray
  // when shadows are on, plus ambient) times this sample's albedo; the cosine and the pdf cancel.
  void indirect(int y, Sample* s, PassCost* cost) {
    std::vector<RTCRayHit> rays;
    std::vector<size_t> owner;
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) continue;
      Rng rng(hash_of(seed_, kBounce, uint64_t(view_), uint64_t(y) * row_count() + i));
      rays.push_back(make_ray_hit(s[i].pos + s[i].normal * eps_, cosine_direction(s[i].normal, rng), 0, 1e30));
      owner.push_back(i);
    }
    tracer_.intersect(rays.data(), rays.size(), false);
    cost->rays += rays.size();
    const Mesh& m = scene_.mesh;
    std::vector<Vec3> radiance(rays.size()), lit(rays.size()), albedo(rays.size());
    std::vector<RTCRay> shadow;
    std::vector<size_t> shadow_owner;
    for (size_t j = 0; j < rays.size(); ++j) {
      const RTCRayHit& rh = rays[j];
      const Vec3 d{rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z};
      if (!is_hit(rh)) {
        radiance[j] = miss_radiance(d);
        continue;
      }
      const uint32_t* tri = &m.indices[3 * size_t(rh.hit.primID)];
      const double u = rh.hit.u, v = rh.hit.v;
      Vec3 n = normalize(m.normal(tri[0]) * (1 - u - v) + m.normal(tri[1]) * u + m.normal(tri[2]) * v);
      if (dot(n, d) > 0) n = n * -1.0;
      const Vec3 p = Vec3{rh.ray.org_x, rh.ray.org_y, rh.ray.org_z} + d * double(rh.ray.tfar);
      const Material& mat = scene_.materials[m.material[rh.hit.primID]];
      albedo[j] = fx_.has(Effect::kTextures) ? textured_albedo(mat, p, n) : mat.albedo;
      Vec3 light = ambient();
      if (!unlit_) {
        const LightSample l = light_at(scene_.light, p);
        const double c = dot(n, l.to_light);
        if (c > 0) {
          lit[j] = l.radiance * c;
          if (fx_.has(Effect::kShadows)) {
            shadow.push_back(make_ray(p + n * eps_, l.to_light, 0, std::min(l.distance, 1e30) - eps_));
            shadow_owner.push_back(j);
          } else {
            light = light + lit[j];
          }
        }
      }
      radiance[j] = mul(albedo[j], light);
    }
    if (!shadow.empty()) {
      tracer_.occluded(shadow.data(), shadow.size(), false);
      cost->rays += shadow.size();
      for (size_t q = 0; q < shadow.size(); ++q) {
        const size_t j = shadow_owner[q];
        if (!is_blocked(shadow[q])) radiance[j] = radiance[j] + mul(albedo[j], lit[j]);
      }
    }
    for (size_t j = 0; j < rays.size(); ++j) s[owner[j]].indirect = mul(s[owner[j]].albedo, radiance[j]);
  }

  void specular(Sample* s) {
    for (size_t i = 0; i < row_count(); ++i) {
      if (!s[i].hit) continue;
      const Material& mat = scene_.materials[s[i].material];
      if (mat.specular <= 0) continue;
      const LightSample l = light_at(scene_.light, s[i].pos);
      if (dot(s[i].normal, l.to_light) <= 0) continue;
      const Vec3 h = normalize(l.to_light - s[i].dir);
      s[i].specular = l.radiance * (mat.specular * std::pow(std::max(0.0, dot(s[i].normal, h)), mat.shininess));
    }
  }

  void resolve(const Sample* s, float* out) {
    const Vec3 amb = ambient();
    for (int x = 0; x < k_.width; ++x) {
      Vec3 sum;
      for (int q = 0; q < spp_; ++q) {
        const Sample& a = s[size_t(x) * spp_ + q];
        if (!a.hit) {
          sum = sum + a.background;
          continue;
        }
        sum = sum + mul(a.albedo, amb * a.ao + a.direct * a.visibility) + a.specular * a.visibility + a.indirect;
      }
      out[3 * x] = float(sum.x / spp_), out[3 * x + 1] = float(sum.y / spp_), out[3 * x + 2] = float(sum.z / spp_);
    }
  }

  const Scene& scene_;
  const Tracer& tracer_;
  const Intrinsics& k_;
  const Pose& pose_;
  const EffectSet& fx_;
  uint64_t seed_;
  int view_;
  int spp_ = 1;
  double eps_ = 1e-4;
  bool unlit_ = false;
  Vec3 eye_;
  float gain_ = 1;
};

}  // namespace

Image render_view(const Scene& scene, const Tracer& tracer, const Intrinsics& k, const Pose& pose,
                  const EffectSet& effects, uint64_t seed, int view, CaptureStats* stats) {
  return ViewRenderer(scene, tracer, k, pose, effects, seed, view).render(stats);
}

}  // namespace gss::synth

// Embree scene of one triangle mesh. Rays go through Embree's stream API (rtcIntersect1M/rtcOccluded1M):
// callers hand over a row or a batch at a time, which lets Embree use packets for coherent rays.
#pragma once
#include <embree3/rtcore.h>

#include <cstddef>

#include "synth/mesh.h"
#include "synth/vec.h"

namespace gss::synth {

class Tracer {
 public:
  explicit Tracer(const Mesh& mesh);
  ~Tracer();
  Tracer(const Tracer&) = delete;
  Tracer& operator=(const Tracer&) = delete;

  // Closest hits: hit.geomID is RTC_INVALID_GEOMETRY_ID for a miss, else hit.primID / u / v / ray.tfar.
  void intersect(RTCRayHit* rays, size_t count, bool coherent) const;
  // Any hit: ray.tfar becomes -inf where the ray is blocked.
  void occluded(RTCRay* rays, size_t count, bool coherent) const;

  double build_seconds() const { return build_seconds_; }

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  double build_seconds_ = 0;
  bool streams_ = true;  // GSS_SYNTH_STREAMS=0 traces one ray at a time, to measure what streams buy
};

inline RTCRay make_ray(Vec3 org, Vec3 dir, double tnear, double tfar) {
  RTCRay r;
  r.org_x = float(org.x), r.org_y = float(org.y), r.org_z = float(org.z);
  r.dir_x = float(dir.x), r.dir_y = float(dir.y), r.dir_z = float(dir.z);
  r.tnear = float(tnear);
  r.tfar = float(tfar);
  r.time = 0;
  r.mask = 0xFFFFFFFFu;
  r.id = 0;
  r.flags = 0;
  return r;
}

inline RTCRayHit make_ray_hit(Vec3 org, Vec3 dir, double tnear, double tfar) {
  RTCRayHit rh;
  rh.ray = make_ray(org, dir, tnear, tfar);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

inline bool is_hit(const RTCRayHit& rh) { return rh.hit.geomID != RTC_INVALID_GEOMETRY_ID; }
inline bool is_blocked(const RTCRay& r) { return !(r.tfar >= 0.0f); }

}  // namespace gss::synth

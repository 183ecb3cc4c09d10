#include "synth/tracer.h"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>

#include "core/env.h"
#include "gsscale/errors.h"

namespace gss::synth {
namespace {

void check(RTCDevice device, const char* what) {
  const RTCError err = rtcGetDeviceError(device);
  if (err != RTC_ERROR_NONE) throw Error(std::string("Embree: ") + what + " failed (error " + std::to_string(err) + ")");
}

}  // namespace

Tracer::Tracer(const Mesh& mesh) {
  const auto t0 = std::chrono::steady_clock::now();
  if (mesh.triangle_count() == 0) throw Error("Embree: the scene has no triangles");
  streams_ = env_flag("GSS_SYNTH_STREAMS", streams_);
  device_ = rtcNewDevice(nullptr);
  if (device_ == nullptr) throw Error("Embree: rtcNewDevice failed (unsupported CPU?)");
  try {
    scene_ = rtcNewScene(device_);
    check(device_, "rtcNewScene");
    // Robust traversal: rays leaving a surface with a small offset must not slip through shared edges.
    rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), mesh.vertex_count()));
    auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                               3 * sizeof(unsigned), mesh.triangle_count()));
    check(device_, "rtcSetNewGeometryBuffer");
    std::memcpy(v, mesh.positions.data(), mesh.positions.size() * sizeof(float));
    std::memcpy(idx, mesh.indices.data(), mesh.indices.size() * sizeof(unsigned));
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene_, geom);
    rtcReleaseGeometry(geom);
    rtcCommitScene(scene_);
    check(device_, "rtcCommitScene");
  } catch (...) {
    if (scene_) rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
    throw;
  }
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Tracer::~Tracer() {
  rtcReleaseScene(scene_);
  rtcReleaseDevice(device_);
}

void Tracer::intersect(RTCRayHit* rays, size_t count, bool coherent) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  if (streams_) {
    rtcIntersect1M(scene_, &ctx, rays, static_cast<unsigned>(count), sizeof(RTCRayHit));
  } else {
    for (size_t i = 0; i < count; ++i) rtcIntersect1(scene_, &ctx, &rays[i]);
  }
}

void Tracer::occluded(RTCRay* rays, size_t count, bool coherent) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  if (streams_) {
    rtcOccluded1M(scene_, &ctx, rays, static_cast<unsigned>(count), sizeof(RTCRay));
  } else {
    for (size_t i = 0; i < count; ++i) rtcOccluded1(scene_, &ctx, &rays[i]);
  }
}

}  // namespace gss::synth

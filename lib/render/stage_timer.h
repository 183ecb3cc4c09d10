// Optional per-stage timing of the render pipeline: when a StageTimer is passed, each stage is followed by
// a wait on the device and its wall time is added under the stage's name (benchmarks only: the waits
// serialize the pipeline).
#pragma once
#include <chrono>
#include <map>
#include <string>

#include "runtime/context.h"

namespace gss {

class StageTimer {
 public:
  void start() { t0_ = std::chrono::steady_clock::now(); }
  // Waits for the device, then charges the time since start() (or the previous stop) to `stage`.
  void stop(const Context& ctx, const std::string& stage) {
    ctx.finish();
    const auto t1 = std::chrono::steady_clock::now();
    ms_[stage] += std::chrono::duration<double, std::milli>(t1 - t0_).count();
    t0_ = t1;
  }
  const std::map<std::string, double>& ms() const { return ms_; }
  void clear() { ms_.clear(); }

 private:
  std::chrono::steady_clock::time_point t0_;
  std::map<std::string, double> ms_;
};

// Helpers for the pipeline code: no-ops without a timer.
inline void stage_start(StageTimer* t) {
  if (t) t->start();
}
inline void stage_stop(StageTimer* t, const Context& ctx, const char* stage) {
  if (t) t->stop(ctx, stage);
}

}  // namespace gss

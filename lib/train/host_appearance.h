// The appearance half of the model in gsscale offload mode (GS-Scale's selective offloading;
// docs/offload.md, "Where things live"): opacity logits and SH coefficients of every Gaussian with their
// Adam moments, in mapped host memory (CL_MEM_ALLOC_HOST_PTR, so uploads of the visible rows come from
// pinned pages), updated by the host Adam with deferred updates. The geometry half stays on the device in the
// TrainableScene.
#pragma once
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include "optim/deferred_adam.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

// An array in a mapped host buffer, mapped for its whole life (the device never reads it directly: the
// visible rows are gathered on the host and uploaded). Parameters are float; an Adam moment array is
// float or, with --host-precision fp16/bf16, 16-bit (optim/host_precision.h), half the host bytes.
class HostArray {
 public:
  HostArray(Context& ctx, const char* owner, size_t count, HostPrecision storage = HostPrecision::fp32,
            MomentKind kind = MomentKind::first);
  ~HostArray();
  HostArray(const HostArray&) = delete;
  HostArray& operator=(const HostArray&) = delete;
  // The float elements; throws gss::Error on a 16-bit array (use raw() and the storage).
  float* data() {
    if (storage_ != HostPrecision::fp32) throw_not_float();
    return static_cast<float*>(ptr_);
  }
  const float* data() const { return const_cast<HostArray*>(this)->data(); }
  void* raw() { return ptr_; }
  const void* raw() const { return ptr_; }
  size_t size() const { return count_; }
  HostPrecision storage() const { return storage_; }
  // The whole array from / to a device buffer of size() floats, converted to / from the storage.
  void read_from(const Buffer& src);
  void write_to(Buffer& dst) const;
  // The whole array as floats / from floats (size() values), converted from / to the storage.
  std::vector<float> to_floats() const;
  void from_floats(const float* values);

 private:
  [[noreturn]] void throw_not_float() const;
  Buffer buffer_;
  void* ptr_ = nullptr;
  size_t count_ = 0;
  HostPrecision storage_;
  MomentKind kind_;
};

// Optional accounting of what apply_pending costs (benchmarks): wall time and the bytes the host Adam
// touches. Over R rows with m touched and f forced (15 skips) rows, with b = 4 + 2 * (moment bytes: 4 for
// fp32, 2 for fp16/bf16) the bytes of one element's param, m, v, summed over the tensors' widths w
// (opacity 1, SH 3K), plus the ids and the skip counters the two tensors share:
//   deferred: sum_w [(m + f) * w * b * 2 (read + write) + m * w * 4 (gradients)] + m * 4 + R * 2;
//   dense:    sum_w [R * w * b * 2 + m * w * 4] + m * 4 + R * 2.
// The forced rows are counted by a scan of the counters before the step, outside the timed interval.
// hidden_seconds: the part of `seconds` that ran before the step that started it on its thread (parameter
// forwarding) waited for it, i.e. under the device work of that step; 0 where it runs in the step.
struct HostAdamTraffic {
  double seconds = 0;  // inside HostAdam::step, both tensors
  double hidden_seconds = 0;
  uint64_t bytes = 0;
  // Summed over calls: moved = rows updated = touched - ahead (moved already by forward_rows) + forced.
  uint64_t touched_rows = 0, forced_rows = 0, ahead_rows = 0, moved_rows = 0;
  uint64_t row_moves = 0;  // Adam moves of a whole row, exact-mode replays included (arithmetic, not traffic)
  int calls = 0;
  std::chrono::steady_clock::time_point last_start, last_end;  // the timed interval of the last call
  void clear() { *this = HostAdamTraffic{}; }
  // The last call ran on another thread, which the caller started waiting for at `wait_start`.
  void add_hidden(std::chrono::steady_clock::time_point wait_start) {
    const auto hidden_end = std::min(wait_start, last_end);
    if (hidden_end > last_start) hidden_seconds += std::chrono::duration<double>(hidden_end - last_start).count();
  }
};

struct AppearanceLrs {
  float opacity, sh0, shN;
};

struct HostAppearance {
  // moments: storage of the Adam moments (--host-precision); the parameters are always float.
  HostAppearance(Context& ctx, size_t rows, int K, DeferredMode mode, const AppearanceLrs& lrs,
                 HostPrecision moments = HostPrecision::fp32);

  size_t rows;
  int K;  // SH coefficients per Gaussian; a SH row holds 3K floats
  AppearanceLrs lrs;
  HostArray opacity, opacity_m, opacity_v;  // [N]
  HostArray sh, sh_m, sh_v;                 // [N, K, 3]  (the moments possibly 16-bit, see HostArray)
  // One host Adam for both tensors, opacity (tensor 0) and SH (tensor 1): the same rows are touched, so
  // they share one set of skip counters and one job list per step.
  HostAdam adam;
  static constexpr size_t opacity_tensor = 0, sh_tensor = 1;
  HostAdamTraffic* traffic = nullptr;  // optional, see HostAdamTraffic

  // The gradients of the last step, applied by the host Adam while the device runs the next step.
  struct Pending {
    int step = 0;  // 0 = nothing pending
    std::vector<uint32_t> ids;
    std::vector<float> v_opacity, v_sh;  // [M], [M, 3K]
  } pending;

  // Applies the pending step's Adam (if any) now.
  void apply_pending();
  // apply_pending, then brings every deferred row up to date (before densify, evaluation and saving).
  void sync();
  // Writes the rows `ids` as they will be after the pending step (parameter forwarding, GS-Scale §4.3.3)
  // into opacity_out [M] and sh_out [M, 3K]. With nothing pending this is a plain gather. In exact mode the
  // rows are moved in place (HostAdam::forward_rows_in_place), so apply_pending does not replay them again.
  void forward_rows(const std::vector<uint32_t>& ids, float* opacity_out, float* sh_out);
};

// Densification of the host appearance, the host side of densify_step's HostAppearanceHooks
// (host_appearance_densify.cpp). `a` must be up to date (sync()). refined: the rows after a refine in the
// device scatter's order (cl/densify.cl: codes [N], offsets [N + 1], m rows), parameters copied to every
// surviving row, moments copied for kept rows and zero for new ones (split children, clones); the host
// Adams keep their step count and learning-rate history. reset_opacity: opacity = min(opacity, max_logit)
// and its moments zero, on every row.
std::unique_ptr<HostAppearance> refined_appearance(Context& ctx, HostAppearance& a, const std::vector<uint32_t>& codes,
                                                   const std::vector<uint32_t>& offsets, uint32_t m);
void reset_opacity(HostAppearance& a, float max_logit);

}  // namespace gss

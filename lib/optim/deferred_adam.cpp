// Host Adam with deferred updates (GS-Scale §4.3). See deferred_adam.h for the contract.
//
// Derivation of the approx mode's w_scale table (paper Eq. 3, Fig. 10 lines 14-23), in our indexing.
// A row last moved at step a holds m_a, v_a, w_a; steps a+1 .. e had zero gradient (k = e - a skips).
// For a skipped step s = a + i: m_s = b1^i m_a, v_s = b2^i v_a, and Adam moves the weight by
//   lr_s / (1 - b1^s) * m_s / (sqrt(v_s) / sqrt(1 - b2^s) + eps).
// Dropping eps from the denominator makes every term proportional to m_a / sqrt(v_a):
//   w_e = w_a - m_a / sqrt(v_a) * W_e(k),   W_e(k) = sum_{i=1..k} lr_{a+i} * r^i * f(a+i),
//   r = b1 / sqrt(b2),   f(s) = sqrt(1 - b2^s) / (1 - b1^s).
// Peeling off the oldest term gives the recurrence the paper's LUT loop uses (with s = e - k + 1):
//   W_e(0) = 0,   W_e(k) = r * W_e(k-1) + r * lr_{e-k+1} * f(e-k+1).
// The paper then puts eps back as m_a / (sqrt(v_a) + eps) so a never-touched row (m = v = 0) gives 0,
// not 0/0. The tables are computed in double per step (16 entries) and rounded to float once.
// What approx loses against exact: (1) eps, which only matters where sqrt(v-hat) is not >> eps (tiny
// gradients); (2) rounding: b1^k m is one rounding where the replay does k, and the k weight moves
// become one. The test measures the drift over 10k steps and bounds it.
#include "optim/deferred_adam.h"

// Contraction of a*b+c into fma would round differently on the vector and scalar paths and differ from
// the device kernel (cl/adam.cl has FP_CONTRACT OFF). The default x86-64 build has no FMA; a build with
// -mfma or -march=native gets contraction turned off here.
#if defined(__FMA__) && defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "gsscale/errors.h"

#if defined(__x86_64__) || defined(_M_X64)
#define GSS_HADAM_X86 1
#include <immintrin.h>
#if defined(__GNUC__) && !defined(__clang__)
#define GSS_HADAM_AVX2 1  // the AVX2 copy is compiled with GCC's target pragma
#endif
#endif

namespace gss {

namespace {

// Per-step constants of one Adam move, as cl/adam.cl receives them (from double, rounded once).
struct MoveConsts {
  const float* step_size;  // [width] lr_s * column scale / (1 - b1^s)
  float bc2_sqrt;          // sqrt(1 - b2^s)
};

struct RowConsts {
  float b1, one_minus_b1, b2, one_minus_b2, eps;
};

struct ScalarMath {
  static float sqrt(float x) { return std::sqrt(x); }
};

namespace scalar_path {
struct V {
  using T = float;
  static constexpr uint32_t lanes = 1;
  static T zero() { return 0.f; }
  static T set1(float x) { return x; }
  static T load(const float* p) { return *p; }
  static void store(float* p, T x) { *p = x; }
  static T add(T a, T b) { return a + b; }
  static T sub(T a, T b) { return a - b; }
  static T mul(T a, T b) { return a * b; }
  static T div(T a, T b) { return a / b; }
  static T sqrt(T a) { return std::sqrt(a); }
};
using Scal = ScalarMath;
#include "optim/deferred_adam_rows.inc"
}  // namespace scalar_path

#ifdef GSS_HADAM_X86
namespace sse2_path {
struct V {
  using T = __m128;
  static constexpr uint32_t lanes = 4;
  static T zero() { return _mm_setzero_ps(); }
  static T set1(float x) { return _mm_set1_ps(x); }
  static T load(const float* p) { return _mm_loadu_ps(p); }
  static void store(float* p, T x) { _mm_storeu_ps(p, x); }
  static T add(T a, T b) { return _mm_add_ps(a, b); }
  static T sub(T a, T b) { return _mm_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm_mul_ps(a, b); }
  static T div(T a, T b) { return _mm_div_ps(a, b); }
  static T sqrt(T a) { return _mm_sqrt_ps(a); }
};
using Scal = ScalarMath;
#include "optim/deferred_adam_rows.inc"
}  // namespace sse2_path

#ifdef GSS_HADAM_AVX2
#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2_path {
struct V {
  using T = __m256;
  static constexpr uint32_t lanes = 8;
  static T zero() { return _mm256_setzero_ps(); }
  static T set1(float x) { return _mm256_set1_ps(x); }
  static T load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, T x) { _mm256_storeu_ps(p, x); }
  static T add(T a, T b) { return _mm256_add_ps(a, b); }
  static T sub(T a, T b) { return _mm256_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm256_mul_ps(a, b); }
  static T div(T a, T b) { return _mm256_div_ps(a, b); }
  static T sqrt(T a) { return _mm256_sqrt_ps(a); }
};
// The tail's scalar sqrt inside this region compiles to vsqrtss: still the correctly rounded sqrt.
struct AvxScalarMath {
  static float sqrt(float x) { return std::sqrt(x); }
};
using Scal = AvxScalarMath;
#include "optim/deferred_adam_rows.inc"
}  // namespace avx2_path
#pragma GCC pop_options
#endif  // GSS_HADAM_AVX2
#endif

using ExactFn = void (*)(float*, float*, float*, const float*, uint32_t, const RowConsts&, const MoveConsts*, int);
using ApproxFn = void (*)(float*, float*, float*, const float*, uint32_t, const RowConsts&, const float*, float,
                          float, const MoveConsts*);

int best_simd_level() {
#ifdef GSS_HADAM_X86
#ifdef GSS_HADAM_AVX2
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") ? 2 : 1;
#else
  return 1;
#endif
#else
  return 0;
#endif
}

int g_simd_level = best_simd_level();

// A parallel region costs a few microseconds to start and join (much more when the cores are shared),
// so small updates run on the calling thread. Which thread runs a row never changes its bits.
bool parallel_worth(size_t floats) { return floats >= (size_t(1) << 16); }

ExactFn exact_fn() {
#ifdef GSS_HADAM_X86
#ifdef GSS_HADAM_AVX2
  if (g_simd_level >= 2) return avx2_path::exact_row;
#endif
  if (g_simd_level == 1) return sse2_path::exact_row;
#endif
  return scalar_path::exact_row;
}

ApproxFn approx_fn() {
#ifdef GSS_HADAM_X86
#ifdef GSS_HADAM_AVX2
  if (g_simd_level >= 2) return avx2_path::approx_row;
#endif
  if (g_simd_level == 1) return sse2_path::approx_row;
#endif
  return scalar_path::approx_row;
}

}  // namespace

// The constants of the 16 steps ending at `end` (index j = 0 .. 15 is step end - 15 + j), and the approx
// tables for catch-ups of k = 0 .. 15 skipped steps ending at end - 1 (before the current move of step
// `end`) and ending at `end` (flush after step `end`).
struct HostAdam::Window {
  int end = 0;
  std::vector<float> step_size;        // [16][width]
  MoveConsts moves[ring];              // moves[j].step_size -> step_size[j * width]
  std::vector<float> w_scale_step;     // [16][width]: W_{end-1}(k)
  std::vector<float> w_scale_flush;    // [16][width]: W_end(k)
  float b1_pow[ring + 1], b2_pow[ring + 1];  // b^k, k = 0 .. 16, from double
  RowConsts rc;
};

HostAdam::HostAdam(const HostAdamConfig& cfg, size_t rows) : cfg_(cfg), counters_(rows, 0) {
  if (cfg_.width == 0) throw Error("HostAdam: width must be >= 1");
  if (!(cfg_.beta1 >= 0.f && cfg_.beta1 < 1.f) || !(cfg_.beta2 >= 0.f && cfg_.beta2 < 1.f))
    throw Error("HostAdam: betas must be in [0, 1), got " + std::to_string(cfg_.beta1) + ", " +
                std::to_string(cfg_.beta2));
  if (!(cfg_.eps > 0.f) || !std::isfinite(cfg_.eps))
    throw Error("HostAdam: eps must be finite and > 0 (a never-touched row has m = v = 0), got " +
                std::to_string(cfg_.eps));
  if (!cfg_.column_lr_scale.empty() && cfg_.column_lr_scale.size() != cfg_.width)
    throw Error("HostAdam: column_lr_scale has " + std::to_string(cfg_.column_lr_scale.size()) +
                " entries, width is " + std::to_string(cfg_.width));
  if (cfg_.mode == DeferredMode::approx && cfg_.beta2 == 0.f)
    throw Error("HostAdam: approx mode needs beta2 > 0 (w_scale divides by sqrt(beta2))");
}

void HostAdam::set_simd_level(int level) { g_simd_level = std::max(0, std::min(level, best_simd_level())); }

bool HostAdam::pending() const {
  return std::any_of(counters_.begin(), counters_.end(), [](uint8_t c) { return c != 0; });
}

void HostAdam::check_next_step(int step, const char* what) const {
  if (step < 1) throw Error(std::string("HostAdam::") + what + ": step must be >= 1 (1-based), got " +
                            std::to_string(step));
  if (!all_current_ && step != last_step_ + 1)
    throw Error(std::string("HostAdam::") + what + ": step " + std::to_string(step) +
                " does not follow the last step " + std::to_string(last_step_) +
                " while updates are pending (flush() first to jump)");
}

void HostAdam::make_window(int end, float end_lr, bool have_end_lr, Window& w) const {
  const uint32_t width = cfg_.width;
  const double b1 = cfg_.beta1, b2 = cfg_.beta2;
  w.end = end;
  w.rc = RowConsts{cfg_.beta1, float(1.0 - b1), cfg_.beta2, float(1.0 - b2), cfg_.eps};
  w.step_size.assign(size_t(ring) * width, 0.f);
  w.w_scale_step.assign(size_t(ring) * width, 0.f);
  w.w_scale_flush.assign(size_t(ring) * width, 0.f);
  auto col_scale = [&](uint32_t k) { return cfg_.column_lr_scale.empty() ? 1.0 : cfg_.column_lr_scale[k]; };
  auto lr_at = [&](int s) { return (have_end_lr && s == end) ? end_lr : lr_of(s); };
  for (int j = 0; j < ring; ++j) {
    const int s = end - (ring - 1) + j;
    w.moves[j].step_size = w.step_size.data() + size_t(j) * width;
    w.moves[j].bc2_sqrt = 1.f;
    if (s < 1) continue;  // before the first step: never replayed
    const double bc1 = 1.0 - std::pow(b1, s), bc2 = 1.0 - std::pow(b2, s);
    const double lr = lr_at(s);
    // Same rounding as adam.cpp: lr (float) -> double, divided in double, rounded to float once.
    for (uint32_t k = 0; k < width; ++k) w.step_size[size_t(j) * width + k] = float(lr * col_scale(k) / bc1);
    w.moves[j].bc2_sqrt = float(std::sqrt(bc2));
  }
  for (int k = 0; k <= ring; ++k) {
    w.b1_pow[k] = float(std::pow(b1, k));
    w.b2_pow[k] = float(std::pow(b2, k));
  }
  // W_e(k) = r W_e(k-1) + r lr_{e-k+1} f(e-k+1) (derivation at the top of this file).
  const double r = b1 / std::sqrt(b2);
  auto fill = [&](int e, std::vector<float>& out) {
    double acc = 0.0;
    for (int k = 1; k < ring; ++k) {
      const int s = e - k + 1;
      if (s < 1) break;  // no row can have skipped more steps than have been taken
      const double f = std::sqrt(1.0 - std::pow(b2, s)) / (1.0 - std::pow(b1, s));
      acc = r * acc + r * double(lr_at(s)) * f;
      for (uint32_t c = 0; c < width; ++c) out[size_t(k) * width + c] = float(acc * col_scale(c));
    }
  };
  fill(end - 1, w.w_scale_step);
  fill(end, w.w_scale_flush);
}

namespace {

// Where one row's moments are: the stored arrays themselves (fp32), or a per-thread fp32 copy of a 16-bit
// row, widened on construction and rounded back by store().
class MomentRow {
 public:
  MomentRow(void* m, void* v, size_t row, uint32_t width, HostPrecision p) : p_(p), width_(width) {
    if (p == HostPrecision::fp32) {
      m_ = static_cast<float*>(m) + row * width;
      v_ = static_cast<float*>(v) + row * width;
      return;
    }
    thread_local std::vector<float> scratch;
    scratch.resize(size_t(2) * width);
    m_ = scratch.data();
    v_ = m_ + width;
    m16_ = static_cast<uint16_t*>(m) + row * width;
    v16_ = static_cast<uint16_t*>(v) + row * width;
    decode_moments(m16_, m_, width, p, MomentKind::first);
    decode_moments(v16_, v_, width, p, MomentKind::second);
  }
  float* m() { return m_; }
  float* v() { return v_; }
  void store() {
    if (p_ == HostPrecision::fp32) return;
    encode_moments(m_, m16_, width_, p_, MomentKind::first);
    encode_moments(v_, v16_, width_, p_, MomentKind::second);
  }

 private:
  HostPrecision p_;
  uint32_t width_;
  float *m_ = nullptr, *v_ = nullptr;
  uint16_t *m16_ = nullptr, *v16_ = nullptr;
};

}  // namespace

void HostAdam::step(float* params, void* exp_avg, void* exp_avg_sq, const uint32_t* ids, const float* grads,
                    size_t n_ids, int step, float lr) {
  check_next_step(step, "step");
  const size_t rows = counters_.size();
  const uint32_t width = cfg_.width;
  uint8_t* cnt = counters_.data();
  // Validate and mark the touched rows (bit 7) before changing anything, serially: an out-of-range or
  // repeated id would otherwise be a race in the parallel loop below.
  for (size_t j = 0; j < n_ids; ++j) {
    const uint32_t id = ids[j];
    if (id >= rows || (cnt[id] & 0x80)) {
      for (size_t i = 0; i < j; ++i) cnt[ids[i]] &= 0x0F;  // undo the marks
      throw Error("HostAdam::step: id " + std::to_string(id) + " at position " + std::to_string(j) +
                  (id >= rows ? " is out of range (rows " + std::to_string(rows) + ")" : " is repeated"));
    }
    cnt[id] |= 0x80;
  }

  lr_ring_[unsigned(step) % ring] = lr;
  Window w;
  make_window(step, lr, true, w);
  const ExactFn exact = exact_fn();
  const ApproxFn approx = approx_fn();
  const RowConsts rc = w.rc;
  const DeferredMode mode = cfg_.mode;
  const MoveConsts* cur = &w.moves[ring - 1];

  // Row update with c skipped steps before this one and gradient g (nullptr: zero). Exact/dense: the c
  // replayed moves are window entries 15-c .. 14, the current move entry 15.
  const HostPrecision storage = cfg_.moments;
  const size_t moment_bytes = host_precision_bytes(storage);
  auto update = [&](size_t id, int c, const float* g) {
    float* p = params + id * width;
    MomentRow row(exp_avg, exp_avg_sq, id, width, storage);
    if (mode == DeferredMode::approx)
      approx(p, row.m(), row.v(), g, width, rc, c ? w.w_scale_step.data() + size_t(c) * width : nullptr,
             w.b1_pow[c + 1], w.b2_pow[c + 1], cur);
    else
      exact(p, row.m(), row.v(), g, width, rc, &w.moves[ring - 1 - c], c + 1);
    row.store();
  };

  // The touched rows are scattered: prefetch the rows a few ids ahead so their cache misses overlap
  // with the current row's arithmetic (the hardware prefetcher cannot guess the next id).
  const long long n = (long long)n_ids;
  const size_t row_bytes = size_t(width) * sizeof(float), moment_row_bytes = size_t(width) * moment_bytes;
  const char* m_bytes = static_cast<const char*>(exp_avg);
  const char* v_bytes = static_cast<const char*>(exp_avg_sq);
  constexpr long long ahead = 8;
#pragma omp parallel for schedule(static) if (parallel_worth(size_t(n) * width))
  for (long long j = 0; j < n; ++j) {
    if (j + ahead < n) {
      const size_t nid = ids[j + ahead];
      for (size_t off = 0; off < row_bytes; off += 64)
        __builtin_prefetch(reinterpret_cast<const char*>(params + nid * width) + off, 1);
      for (size_t off = 0; off < moment_row_bytes; off += 64) {
        __builtin_prefetch(m_bytes + nid * moment_row_bytes + off, 1);
        __builtin_prefetch(v_bytes + nid * moment_row_bytes + off, 1);
      }
    }
    const uint32_t id = ids[j];
    update(id, cnt[id] & 0x0F, grads + size_t(j) * width);
  }

  // Every row: clear the touched mark; untouched rows move (dense), are forced after 15 skips (paper
  // Fig. 10 line 11), or count one more skip.
  const long long nr = (long long)rows;
  if (mode == DeferredMode::dense) {
#pragma omp parallel for schedule(static) if (parallel_worth(rows * width))
    for (long long i = 0; i < nr; ++i) {
      if (cnt[i] & 0x80) cnt[i] = 0;
      else update(size_t(i), 0, nullptr);
    }
  } else {
#pragma omp parallel for schedule(static) if (parallel_worth(rows * 4))
    for (long long i = 0; i < nr; ++i) {
      const uint8_t c = cnt[i];
      if (c & 0x80) {
        cnt[i] = 0;
      } else if (c >= max_skips) {
        update(size_t(i), c, nullptr);
        cnt[i] = 0;
      } else {
        cnt[i] = uint8_t(c + 1);
      }
    }
  }
  last_step_ = step;
  all_current_ = (mode == DeferredMode::dense) || rows == 0;
}

void HostAdam::flush(float* params, void* exp_avg, void* exp_avg_sq) {
  if (all_current_ || last_step_ == 0) {
    all_current_ = true;
    return;
  }
  const uint32_t width = cfg_.width;
  Window w;
  make_window(last_step_, 0.f, false, w);
  const ExactFn exact = exact_fn();
  const ApproxFn approx = approx_fn();
  const RowConsts rc = w.rc;
  const DeferredMode mode = cfg_.mode;
  uint8_t* cnt = counters_.data();
  const long long nr = (long long)counters_.size();
  // A row with c pending skips catches up steps last-c+1 .. last: window entries 16-c .. 15, all zero
  // gradient, no current move.
#pragma omp parallel for schedule(static) if (parallel_worth(counters_.size() * width))
  for (long long i = 0; i < nr; ++i) {
    const int c = cnt[i];
    if (c == 0) continue;
    float* p = params + size_t(i) * width;
    MomentRow row(exp_avg, exp_avg_sq, size_t(i), width, cfg_.moments);
    if (mode == DeferredMode::approx)
      approx(p, row.m(), row.v(), nullptr, width, rc, w.w_scale_flush.data() + size_t(c) * width, w.b1_pow[c],
             w.b2_pow[c], nullptr);
    else
      exact(p, row.m(), row.v(), nullptr, width, rc, &w.moves[ring - c], c);
    row.store();
    cnt[i] = 0;
  }
  all_current_ = true;
}

void HostAdam::forward_rows(const float* params, const void* exp_avg, const void* exp_avg_sq,
                            const uint32_t* ids, size_t n_ids, const int64_t* grad_index, const float* grads,
                            int step, float lr, float* out) const {
  check_next_step(step, "forward_rows");
  const size_t rows = counters_.size();
  const uint32_t width = cfg_.width;
  for (size_t i = 0; i < n_ids; ++i)
    if (ids[i] >= rows)
      throw Error("HostAdam::forward_rows: id " + std::to_string(ids[i]) + " at position " + std::to_string(i) +
                  " is out of range (rows " + std::to_string(rows) + ")");
  Window w;
  make_window(step, lr, true, w);
  const ExactFn exact = exact_fn();
  const ApproxFn approx = approx_fn();
  const RowConsts rc = w.rc;
  const DeferredMode mode = cfg_.mode;
  const MoveConsts* cur = &w.moves[ring - 1];
  const uint8_t* cnt = counters_.data();
  const long long n = (long long)n_ids;
#pragma omp parallel if (parallel_worth(n_ids * width))
  {
    // The same kernels as step(), run on a private copy of the row so the stored state stays as it is.
    std::vector<float> scratch(size_t(3) * width);
    float* p = scratch.data();
    float* m = p + width;
    float* v = m + width;
#pragma omp for schedule(static)
    for (long long i = 0; i < n; ++i) {
      const size_t id = ids[i];
      const int c = (mode == DeferredMode::dense) ? 0 : (cnt[id] & 0x0F);
      const float* g = nullptr;
      if (!grad_index) g = grads + size_t(i) * width;
      else if (grad_index[i] >= 0) g = grads + size_t(grad_index[i]) * width;
      std::copy(params + id * width, params + id * width + width, p);
      if (cfg_.moments == HostPrecision::fp32) {
        const float* m32 = static_cast<const float*>(exp_avg) + id * width;
        const float* v32 = static_cast<const float*>(exp_avg_sq) + id * width;
        std::copy(m32, m32 + width, m);
        std::copy(v32, v32 + width, v);
      } else {
        decode_moments(static_cast<const uint16_t*>(exp_avg) + id * width, m, width, cfg_.moments, MomentKind::first);
        decode_moments(static_cast<const uint16_t*>(exp_avg_sq) + id * width, v, width, cfg_.moments,
                       MomentKind::second);
      }
      if (mode == DeferredMode::approx)
        approx(p, m, v, g, width, rc, c ? w.w_scale_step.data() + size_t(c) * width : nullptr, w.b1_pow[c + 1],
               w.b2_pow[c + 1], cur);
      else
        exact(p, m, v, g, width, rc, &w.moves[ring - 1 - c], c + 1);
      std::copy(p, p + width, out + size_t(i) * width);
    }
  }
}

void HostAdam::resize(size_t rows) { counters_.resize(rows, 0); }

void HostAdam::permute(const uint32_t* src, size_t new_rows) {
  std::vector<uint8_t> next(new_rows, 0);
  const size_t old_rows = counters_.size();
  for (size_t i = 0; i < new_rows; ++i) {
    if (src[i] == std::numeric_limits<uint32_t>::max()) continue;
    if (src[i] >= old_rows)
      throw Error("HostAdam::permute: src[" + std::to_string(i) + "] = " + std::to_string(src[i]) +
                  " is out of range (rows " + std::to_string(old_rows) + ")");
    next[i] = counters_[src[i]];
  }
  counters_.swap(next);
  all_current_ = all_current_ || !pending();
}

}  // namespace gss

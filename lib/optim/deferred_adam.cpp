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
//
// How the rows are scheduled (the arithmetic is host_adam_kernels.h):
//  - Every constant of a move depends only on its step (and the column's lr scale), so all rows that
//    skipped the same number of steps c replay the same constants. step(), flush() and forward_rows()
//    therefore group their rows by c (the paper's update_ids, Fig. 10 line 11, sorted by counter).
//  - A row narrower than a wide vector (opacity: 1 float) would run its replay one float at a time, a
//    chain of dependent sqrt and divides per move. Rows of one group are gathered instead, 32 floats at
//    a time, into one contiguous run the vector kernels sweep, with the column constants repeated per
//    row; 32 consecutive rows of one group that lie next to each other (with consecutive gradient rows)
//    are such a run already and are swept in place (plan_batches). Every element still goes through its
//    own moves in the same order: the same bits.
//  - Tensors sharing rows (opacity and SH) run the same job list one after the other.
//  - Dense mode streams over all rows in order (the hardware prefetcher sees sequential access); the
//    deferred modes visit only the grouped rows and prefetch the rows a few jobs ahead.
//  - Rows are handed to threads dynamically: on a shared machine a descheduled thread with a fixed share
//    would hold the others at the barrier. Each row is read and written by one thread and nothing is
//    reduced across rows, so the schedule never changes the bits.
#include "optim/deferred_adam.h"

// The tables are double arithmetic rounded once: keep them free of contraction too (a -mfma build).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "gsscale/errors.h"
#include "optim/adam.h"
#include "optim/host_adam_kernels.h"

namespace gss {

namespace {

using host_adam::ApproxFn;
using host_adam::ExactFn;
using host_adam::MoveConsts;
using host_adam::RowConsts;

constexpr int ring = HostAdam::ring;

// Rows gathered into one run of the kernels: a wide row is its own run; narrower rows are batched to about
// 32 floats (two AVX-512 vectors, four AVX2 ones).
uint32_t batch_rows(uint32_t width) { return width >= 16 ? 1 : (32 + width - 1) / width; }

// A parallel region costs a few microseconds to start and join (much more when the cores are shared),
// so small updates run on the calling thread. Which thread runs a row never changes its bits.
bool parallel_worth(size_t floats) { return floats >= (size_t(1) << 16); }

// The constants of the 16 steps ending at `end` (index j = 0 .. 15 is step end - 15 + j), and the approx
// tables for catch-ups of k = 0 .. 15 skipped steps ending at end - 1 (before the current move of step
// `end`) and ending at `end` (flush after step `end`). Each table row holds `stride` floats: the column
// pattern repeated for every row of a batch (batch_rows), so a batch reads its constants contiguously.
struct Window {
  int end = 0;
  uint32_t stride = 0;
  std::vector<float> step_size;      // [16][stride]
  MoveConsts moves[ring];            // moves[j].step_size -> step_size[j * stride]
  std::vector<float> w_scale_step;   // [16][stride]: W_{end-1}(k)
  std::vector<float> w_scale_flush;  // [16][stride]: W_end(k)
  float b1_pow[ring + 1], b2_pow[ring + 1];  // b^k, k = 0 .. 16, from double
  RowConsts rc;
};

// lr_ring: the lr of step s at [s % 16]; with have_end_lr, step `end` uses end_lr instead.
void make_window(const HostAdamConfig& cfg, const float* lr_ring, int end, float end_lr, bool have_end_lr,
                 Window& w) {
  const uint32_t width = cfg.width;
  const uint32_t stride = batch_rows(width) * width;
  const double b1 = cfg.beta1, b2 = cfg.beta2;
  w.end = end;
  w.stride = stride;
  w.rc = RowConsts{cfg.beta1, float(1.0 - b1), cfg.beta2, float(1.0 - b2), cfg.eps};
  w.step_size.assign(size_t(ring) * stride, 0.f);
  auto col_scale = [&](uint32_t k) { return cfg.column_lr_scale.empty() ? 1.0 : cfg.column_lr_scale[k % width]; };
  auto lr_at = [&](int s) { return (have_end_lr && s == end) ? end_lr : lr_ring[unsigned(s) % ring]; };
  for (int j = 0; j < ring; ++j) {
    const int s = end - (ring - 1) + j;
    w.moves[j].step_size = w.step_size.data() + size_t(j) * stride;
    w.moves[j].eps_hat = cfg.eps;
    if (s < 1) continue;  // before the first step: never replayed
    const double bc1 = 1.0 - std::pow(b1, s), bc2 = 1.0 - std::pow(b2, s);
    const double lr = lr_at(s);
    // Same rounding as adam.cpp: lr (float) -> double, the scalars in double, rounded to float once.
    for (uint32_t k = 0; k < stride; ++k)
      w.step_size[size_t(j) * stride + k] = adam_step_size(lr * col_scale(k) / bc1, bc2);
    w.moves[j].eps_hat = adam_eps_hat(cfg.eps, bc2);
  }
  for (int k = 0; k <= ring; ++k) {
    w.b1_pow[k] = float(std::pow(b1, k));
    w.b2_pow[k] = float(std::pow(b2, k));
  }
  if (cfg.mode != DeferredMode::approx) return;
  w.w_scale_step.assign(size_t(ring) * stride, 0.f);
  w.w_scale_flush.assign(size_t(ring) * stride, 0.f);
  // W_e(k) = r W_e(k-1) + r lr_{e-k+1} f(e-k+1) (derivation at the top of this file).
  const double r = b1 / std::sqrt(b2);
  auto fill = [&](int e, std::vector<float>& out) {
    double acc = 0.0;
    for (int k = 1; k < ring; ++k) {
      const int s = e - k + 1;
      if (s < 1) break;  // no row can have skipped more steps than have been taken
      const double f = std::sqrt(1.0 - std::pow(b2, s)) / (1.0 - std::pow(b1, s));
      acc = r * acc + r * double(lr_at(s)) * f;
      for (uint32_t c = 0; c < stride; ++c) out[size_t(k) * stride + c] = float(acc * col_scale(c));
    }
  };
  fill(end - 1, w.w_scale_step);
  fill(end, w.w_scale_flush);
}

// What one call does to a row that skipped c steps: the kernels, the window, and whether the move of the
// window's last step is applied with the row's gradient (step, forward_rows) or only the skipped moves
// are closed (flush).
struct Pass {
  DeferredMode mode;
  ExactFn exact;
  ApproxFn approx;
  const Window* w;
  bool current;

  // The moves of c skipped steps (+ the current one) on n contiguous floats of one group.
  void run(float* p, float* m, float* v, const float* g, uint32_t n, int c) const {
    const Window& win = *w;
    if (mode == DeferredMode::approx) {
      if (current)
        approx(p, m, v, g, n, win.rc, c ? win.w_scale_step.data() + size_t(c) * win.stride : nullptr,
               win.b1_pow[c + 1], win.b2_pow[c + 1], &win.moves[ring - 1]);
      else
        approx(p, m, v, nullptr, n, win.rc, win.w_scale_flush.data() + size_t(c) * win.stride, win.b1_pow[c],
               win.b2_pow[c], nullptr);
    } else if (current) {
      exact(p, m, v, g, n, win.rc, &win.moves[ring - 1 - c], c + 1);
    } else {
      exact(p, m, v, nullptr, n, win.rc, &win.moves[ring - c], c);
    }
  }
};

// One tensor's arrays: rows * width params (float) and moments (float or 16-bit, `storage`); grads rows
// of the step gradient; out: where forward_rows writes (nullptr: update in place); copy: in place, where
// the updated rows are also written (forward_rows_in_place, at Job::out; nullptr: nowhere).
struct Tensor {
  float* p;
  void* m;
  void* v;
  uint32_t width;
  HostPrecision storage;
  const float* grads;
  float* out;
  float* copy = nullptr;
};

// One row to bring up to date: its id, its skipped steps, the row of its gradient in Tensor::grads (-1:
// zero gradient) and, when forwarding, its row of Tensor::out.
struct Job {
  uint32_t row;
  uint32_t out;
  int64_t grad;
  int skips;
};

}  // namespace

// A run of the kernels over jobs [first, first + n) of a call's batch order (narrow rows): gathered into
// the thread's scratch, or, for consecutive rows that lie next to each other, on the arrays themselves.
struct Batch {
  uint32_t first, n;
  bool in_place;
};

struct HostAdamScratch::Buffers {
  std::vector<Job> jobs, grouped, loose;
  std::vector<Batch> batches;
  std::vector<uint32_t> forced;
  std::vector<std::pair<uint32_t, int64_t>> touched;  // dense mode: (row, gradient row), ascending
};

HostAdamScratch::HostAdamScratch() : buffers_(std::make_unique<Buffers>()) {}
HostAdamScratch::HostAdamScratch(const HostAdamScratch&) : HostAdamScratch() {}
HostAdamScratch::~HostAdamScratch() = default;

namespace {

// Per-thread copies of one run: params, moments and gradient of up to `stride` floats.
struct Scratch {
  std::vector<float> p, m, v, g;
  explicit Scratch(uint32_t stride) : p(stride), m(stride), v(stride), g(stride) {}
};

// A row copy; a one-float row as a plain assignment (a memcpy call per float was most of a narrow step).
inline void copy_row(float* dst, const float* src, uint32_t n) {
  if (n == 1) *dst = *src;
  else std::memcpy(dst, src, n * sizeof(float));
}

// The moments of `rows` consecutive rows from `row` on, widened to fp32 / rounded back to the storage.
void load_moments(const Tensor& t, size_t row, float* m, float* v, size_t rows = 1) {
  const uint32_t n = uint32_t(rows * t.width);
  const size_t at = row * t.width;
  if (t.storage == HostPrecision::fp32) {
    copy_row(m, static_cast<const float*>(t.m) + at, n);
    copy_row(v, static_cast<const float*>(t.v) + at, n);
  } else {
    const host_adam::DecodeFn decode = host_adam::kernels().decode;
    decode(static_cast<const uint16_t*>(t.m) + at, m, n, t.storage, MomentKind::first);
    decode(static_cast<const uint16_t*>(t.v) + at, v, n, t.storage, MomentKind::second);
  }
}

void store_moments(const Tensor& t, size_t row, const float* m, const float* v, size_t rows = 1) {
  const uint32_t n = uint32_t(rows * t.width);
  const size_t at = row * t.width;
  if (t.storage == HostPrecision::fp32) {
    copy_row(static_cast<float*>(t.m) + at, m, n);
    copy_row(static_cast<float*>(t.v) + at, v, n);
  } else {
    const host_adam::EncodeFn encode = host_adam::kernels().encode;
    encode(m, static_cast<uint16_t*>(t.m) + at, n, t.storage, MomentKind::first);
    encode(v, static_cast<uint16_t*>(t.v) + at, n, t.storage, MomentKind::second);
  }
}

// Whether both moments of a row are all +0 bits: no gradient has reached the row yet (or its moments were
// reset). A zero-gradient move leaves such a row as it is, bit for bit: m and v stay +0, the denominator is
// eps and the weight moves by +0 (x - +0 == x, -0 included). So its skipped moves can be left out, in exact
// and approx mode alike (approx's catch-up is w_scale * (+0 / eps) = +0 too).
bool moments_all_zero(const float* m, const float* v, uint32_t n) {
  uint32_t bits = 0;
  for (uint32_t k = 0; k < n; ++k) {
    uint32_t a, b;
    std::memcpy(&a, m + k, 4);
    std::memcpy(&b, v + k, 4);
    bits |= a | b;
  }
  return bits == 0;
}

// The jobs[0 .. n) of one skip count, n <= batch_rows(width). A single fp32 row runs in place, or when
// forwarding on its output row and copies of its moments (the stored state is only read); anything else
// goes through the thread's scratch (gathered, run, written back or forwarded). A single row whose moments
// are still zero skips its replay (moments_all_zero); a batch of narrow rows replays them all.
void run_batch(const Pass& pass, const Tensor& t, const Job* jobs, size_t n, Scratch& s) {
  const uint32_t w = t.width;
  int c = jobs[0].skips;
  if (n == 1 && t.storage == HostPrecision::fp32) {
    const size_t r = jobs[0].row;
    const float* g = jobs[0].grad >= 0 ? t.grads + size_t(jobs[0].grad) * w : nullptr;
    float* m = static_cast<float*>(t.m) + r * w;
    float* v = static_cast<float*>(t.v) + r * w;
    if (c > 0 && moments_all_zero(m, v, w)) c = 0;
    if (!t.out) {
      pass.run(t.p + r * w, m, v, g, w, c);
      if (t.copy) copy_row(t.copy + size_t(jobs[0].out) * w, t.p + r * w, w);
      return;
    }
    float* p = t.out + size_t(jobs[0].out) * w;
    copy_row(p, t.p + r * w, w);
    copy_row(s.m.data(), m, w);
    copy_row(s.v.data(), v, w);
    pass.run(p, s.m.data(), s.v.data(), g, w, c);
    return;
  }
  bool any_grad = false;
  for (size_t i = 0; i < n; ++i) {
    const size_t r = jobs[i].row;
    copy_row(s.p.data() + i * w, t.p + r * w, w);
    load_moments(t, r, s.m.data() + i * w, s.v.data() + i * w);
    if (jobs[i].grad >= 0) {
      copy_row(s.g.data() + i * w, t.grads + size_t(jobs[i].grad) * w, w);
      any_grad = true;
    } else {
      std::fill(s.g.data() + i * w, s.g.data() + (i + 1) * w, 0.f);  // +0: the bits of the zero-gradient path
    }
  }
  if (n == 1 && c > 0 && moments_all_zero(s.m.data(), s.v.data(), w)) c = 0;
  pass.run(s.p.data(), s.m.data(), s.v.data(), any_grad ? s.g.data() : nullptr, uint32_t(n * w), c);
  for (size_t i = 0; i < n; ++i) {
    if (t.out) {
      copy_row(t.out + size_t(jobs[i].out) * w, s.p.data() + i * w, w);
      continue;
    }
    const size_t r = jobs[i].row;
    copy_row(t.p + r * w, s.p.data() + i * w, w);
    if (t.copy) copy_row(t.copy + size_t(jobs[i].out) * w, s.p.data() + i * w, w);
    store_moments(t, r, s.m.data() + i * w, s.v.data() + i * w);
  }
}

// Consecutive jobs whose floats lie next to each other: rows r, r + 1 with the same skips, gradient rows
// j, j + 1 (or both zero) and, when forwarding, output rows o, o + 1. A view's rows in Morton order come
// in such runs (TrainConfig::spatial_order).
bool adjacent(const Job& a, const Job& b, bool forwarding) {
  return b.row == a.row + 1 && b.skips == a.skips && (!forwarding || b.out == a.out + 1) &&
         (a.grad < 0 ? b.grad < 0 : b.grad == a.grad + 1);
}

// jobs[0 .. n) of one skip count lying next to each other (adjacent), run as one contiguous stretch of
// n * width floats: in place for fp32 moments, else with the moments widened in the thread's scratch; when
// forwarding, on the output rows and copies of the moments.
void run_stretch(const Pass& pass, const Tensor& t, const Job& first, size_t n, Scratch& s) {
  const uint32_t w = t.width, floats = uint32_t(n * w);
  const size_t r = first.row;
  const float* g = first.grad >= 0 ? t.grads + size_t(first.grad) * w : nullptr;
  if (t.storage == HostPrecision::fp32 && !t.out) {
    pass.run(t.p + r * w, static_cast<float*>(t.m) + r * w, static_cast<float*>(t.v) + r * w, g, floats, first.skips);
    if (t.copy) std::memcpy(t.copy + size_t(first.out) * w, t.p + r * w, floats * sizeof(float));
    return;
  }
  float* p = t.p + r * w;
  if (t.out) {
    p = t.out + size_t(first.out) * w;
    std::memcpy(p, t.p + r * w, floats * sizeof(float));
  }
  load_moments(t, r, s.m.data(), s.v.data(), n);
  pass.run(p, s.m.data(), s.v.data(), g, floats, first.skips);
  if (t.out) return;
  store_moments(t, r, s.m.data(), s.v.data(), n);
  if (t.copy) std::memcpy(t.copy + size_t(first.out) * w, p, floats * sizeof(float));
}

// The batches of narrow rows (batch_rows(width) > 1) into buf.batches. A whole batch of adjacent jobs
// runs in place as one stretch (Batch::first indexes buf.jobs); the other jobs are grouped by skips (a
// stable counting sort into buf.grouped, which Batch::first then indexes) and gathered batch_rows(width)
// at a time. (Shorter stretches in place were measured slower: forward_rows, whose rows' skips change
// along a run, then ran many half-empty batches.)
void plan_batches(uint32_t width, bool forwarding, HostAdamScratch::Buffers& buf) {
  const std::vector<Job>& jobs = buf.jobs;
  const size_t B = batch_rows(width), n = jobs.size();
  buf.loose.clear();
  buf.batches.clear();
  for (size_t i = 0; i < n;) {
    size_t e = i + 1;
    while (e < n && e - i < B && adjacent(jobs[e - 1], jobs[e], forwarding)) ++e;
    if (e - i == B)
      buf.batches.push_back(Batch{uint32_t(i), uint32_t(B), true});
    else
      buf.loose.insert(buf.loose.end(), jobs.begin() + std::ptrdiff_t(i), jobs.begin() + std::ptrdiff_t(e));
    i = e;
  }
  size_t first[ring + 1] = {};  // group c: grouped[first[c] .. first[c + 1])
  for (const Job& j : buf.loose) ++first[j.skips + 1];
  for (int c = 0; c < ring; ++c) first[c + 1] += first[c];
  buf.grouped.resize(buf.loose.size());
  size_t next[ring];
  std::copy(first, first + ring, next);
  for (const Job& j : buf.loose) buf.grouped[next[j.skips]++] = j;
  for (int c = 0; c < ring; ++c)
    for (size_t b = first[c]; b < first[c + 1]; b += B)
      buf.batches.push_back(Batch{uint32_t(b), uint32_t(std::min(B, first[c + 1] - b)), false});
}

// Every job through `pass`, handed to threads dynamically; `moves` (row moves in all) decides whether
// threads are worth starting. Wide rows run one by one in the order given (ascending rows keep neighbours
// on the same pages: grouping them by skips would cost a TLB miss per row); narrow rows in the batches of
// plan_batches. buf.jobs is left as it is: every tensor of a call runs the same list.
void run_jobs(const Pass& pass, const Tensor& t, HostAdamScratch::Buffers& buf, size_t moves) {
  const uint32_t B = batch_rows(t.width);
  if (B > 1) plan_batches(t.width, t.out || t.copy, buf);
  const long long batches = B > 1 ? (long long)buf.batches.size() : (long long)buf.jobs.size();
  if (batches == 0) return;
  // Rows that are prefetched: the wide rows in the given order, or the gathered narrow ones.
  const std::vector<Job>& scattered = B > 1 ? buf.grouped : buf.jobs;
  const Job* job = scattered.data();
  const size_t n_scattered = scattered.size();
  const Job* in_order = buf.jobs.data();
  const Batch* batch = buf.batches.data();
  const size_t ahead = std::max<size_t>(8, B);  // jobs: eight wide rows, or the next batch of narrow ones
  const int chunk = int(std::max<uint32_t>(1, 32 / B));
  const size_t row_bytes = size_t(t.width) * sizeof(float);
  const size_t moment_bytes = size_t(t.width) * host_precision_bytes(t.storage);
  const char* p_bytes = reinterpret_cast<const char*>(t.p);
  const char* m_bytes = static_cast<const char*>(t.m);
  const char* v_bytes = static_cast<const char*>(t.v);
#pragma omp parallel if (parallel_worth(moves * t.width))
  {
    Scratch s(B * t.width);
#pragma omp for schedule(dynamic, chunk)
    for (long long b = 0; b < batches; ++b) {
      if (B > 1 && batch[b].in_place) {
        // The stretch a few batches on starts where the last one ended only within a view's run of rows:
        // ask for its lines (a stretch of 32 one-float rows is two or three lines an array).
        if (b + 4 < batches && batch[b + 4].in_place) {
          const size_t r = in_order[batch[b + 4].first].row, n = batch[b + 4].n;
          for (size_t off = 0; off < n * row_bytes + 63; off += 64)
            __builtin_prefetch(p_bytes + r * row_bytes + off, 1);
          for (size_t off = 0; off < n * moment_bytes + 63; off += 64) {
            __builtin_prefetch(m_bytes + r * moment_bytes + off, 1);
            __builtin_prefetch(v_bytes + r * moment_bytes + off, 1);
          }
        }
        run_stretch(pass, t, in_order[batch[b].first], batch[b].n, s);
        continue;
      }
      const size_t start = B > 1 ? batch[b].first : size_t(b), n = B > 1 ? batch[b].n : 1;
      // Scattered rows defeat the hardware prefetcher: ask for the rows `ahead` jobs on. (Written here, not
      // in a function: GCC finds a function of prefetches free of side effects and drops its calls.)
      for (size_t i = start + ahead; i < std::min(n_scattered, start + ahead + n); ++i) {
        const size_t r = job[i].row;
        for (size_t off = 0; off < row_bytes; off += 64) __builtin_prefetch(p_bytes + r * row_bytes + off, 1);
        for (size_t off = 0; off < moment_bytes; off += 64) {
          __builtin_prefetch(m_bytes + r * moment_bytes + off, 1);
          __builtin_prefetch(v_bytes + r * moment_bytes + off, 1);
        }
      }
      run_batch(pass, t, job + start, n, s);
    }
  }
}

// Dense mode: one move on every row, in row order; the touched rows (sorted by id, with their gradient
// rows) take their gradient, the others zero. Consecutive narrow rows are one contiguous run as they lie.
void run_dense(const Pass& pass, const Tensor& t, size_t rows, const std::vector<std::pair<uint32_t, int64_t>>& touched) {
  const uint32_t w = t.width, B = batch_rows(w);
  const size_t block = size_t(B) * 256;  // rows per scheduled block
  const long long blocks = (long long)((rows + block - 1) / block);
  const bool fp32 = t.storage == HostPrecision::fp32;
#pragma omp parallel if (parallel_worth(rows * w))
  {
    Scratch s(B * w);
#pragma omp for schedule(dynamic, 1)
    for (long long bi = 0; bi < blocks; ++bi) {
      const size_t r0 = size_t(bi) * block, r1 = std::min(rows, r0 + block);
      auto next = std::lower_bound(touched.begin(), touched.end(), std::make_pair(uint32_t(r0), int64_t(-1)));
      for (size_t r = r0; r < r1; r += B) {
        const size_t n = std::min<size_t>(B, r1 - r);
        const float* g = nullptr;
        if (next != touched.end() && next->first < r + n) {
          if (n == 1) {
            g = t.grads + size_t(next->second) * w;
            ++next;
          } else {
            std::fill(s.g.begin(), s.g.begin() + n * w, 0.f);
            for (; next != touched.end() && next->first < r + n; ++next)
              copy_row(s.g.data() + (next->first - r) * w, t.grads + size_t(next->second) * w, w);
            g = s.g.data();
          }
        }
        float* p = t.p + r * w;
        if (fp32) {
          pass.run(p, static_cast<float*>(t.m) + r * w, static_cast<float*>(t.v) + r * w, g, uint32_t(n * w), 0);
          continue;
        }
        load_moments(t, r, s.m.data(), s.v.data(), n);
        pass.run(p, s.m.data(), s.v.data(), g, uint32_t(n * w), 0);
        store_moments(t, r, s.m.data(), s.v.data(), n);
      }
    }
  }
}

// Rows whose counter is exactly `value` (< 0x80; a touched row has bit 7 set), ascending, eight counters at
// a time: z has bit 7 set in exactly the bytes of x equal to value (no borrow between bytes).
void rows_with_counter(const uint8_t* cnt, size_t rows, uint8_t value, std::vector<uint32_t>& out) {
  const uint64_t low7 = 0x7F7F7F7F7F7F7F7Full, pattern = 0x0101010101010101ull * value;
  size_t i = 0;
  for (; i + 8 <= rows; i += 8) {
    uint64_t x;
    std::memcpy(&x, cnt + i, 8);
    const uint64_t y = x ^ pattern;  // zero bytes where the counter equals value
    uint64_t z = ~(((y & low7) + low7) | y | low7);
    for (; z; z &= z - 1) out.push_back(uint32_t(i + size_t(__builtin_ctzll(z) >> 3)));
  }
  for (; i < rows; ++i)
    if (cnt[i] == value) out.push_back(uint32_t(i));
}

}  // namespace

namespace {

void check_config(const HostAdamConfig& cfg, DeferredMode mode) {
  if (cfg.width == 0) throw Error("HostAdam: width must be >= 1");
  if (!(cfg.beta1 >= 0.f && cfg.beta1 < 1.f) || !(cfg.beta2 >= 0.f && cfg.beta2 < 1.f))
    throw Error("HostAdam: betas must be in [0, 1), got " + std::to_string(cfg.beta1) + ", " +
                std::to_string(cfg.beta2));
  if (!(cfg.eps > 0.f) || !std::isfinite(cfg.eps))
    throw Error("HostAdam: eps must be finite and > 0 (a never-touched row has m = v = 0), got " +
                std::to_string(cfg.eps));
  if (!cfg.column_lr_scale.empty() && cfg.column_lr_scale.size() != cfg.width)
    throw Error("HostAdam: column_lr_scale has " + std::to_string(cfg.column_lr_scale.size()) + " entries, width is " +
                std::to_string(cfg.width));
  if (cfg.mode == DeferredMode::approx && cfg.beta2 == 0.f)
    throw Error("HostAdam: approx mode needs beta2 > 0 (w_scale divides by sqrt(beta2))");
  if (cfg.mode != mode) throw Error("HostAdam: tensors sharing rows must have the same mode");
}

// The arrays of tensor k in one call, with its config.
Tensor tensor_of(const HostAdamConfig& cfg, const HostAdam::TensorArgs& a) {
  return Tensor{a.params, a.exp_avg, a.exp_avg_sq, cfg.width, cfg.moments, a.grads, a.out};
}

Pass pass_of(const HostAdamConfig& cfg, const Window& w, bool current) {
  return Pass{cfg.mode, host_adam::kernels().exact, host_adam::kernels().approx, &w, current};
}

}  // namespace

HostAdam::HostAdam(const HostAdamConfig& cfg, size_t rows) : HostAdam(std::vector<HostAdamConfig>{cfg}, rows) {}

HostAdam::HostAdam(std::vector<HostAdamConfig> tensors, size_t rows) : counters_(rows, 0) {
  if (tensors.empty()) throw Error("HostAdam: needs at least one tensor");
  for (HostAdamConfig& cfg : tensors) {
    check_config(cfg, tensors[0].mode);
    tensors_.push_back(TensorState{std::move(cfg)});
  }
}

void HostAdam::set_simd_level(int level) { host_adam::set_simd_level(level); }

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

void HostAdam::step(const TensorArgs* args, const uint32_t* ids, size_t n_ids, int step) {
  check_next_step(step, "step");
  const size_t rows = counters_.size();
  uint8_t* cnt = counters_.data();
  // Validate and mark the touched rows (bit 7) before changing anything, serially: an out-of-range or
  // repeated id would otherwise be a race in the parallel loops below.
  for (size_t j = 0; j < n_ids; ++j) {
    const uint32_t id = ids[j];
    if (id >= rows || (cnt[id] & 0x80)) {
      for (size_t i = 0; i < j; ++i) cnt[ids[i]] &= 0x0F;  // undo the marks
      throw Error("HostAdam::step: id " + std::to_string(id) + " at position " + std::to_string(j) +
                  (id >= rows ? " is out of range (rows " + std::to_string(rows) + ")" : " is repeated"));
    }
    cnt[id] |= 0x80;
  }
  HostAdamScratch::Buffers& buf = scratch_.get();
  // Each tensor's moves of this step, with its lr (kept for later replays) and constants.
  Window w;
  auto each_tensor = [&](auto&& run) {
    for (size_t k = 0; k < tensors_.size(); ++k) {
      TensorState& ts = tensors_[k];
      ts.lr_ring[unsigned(step) % ring] = args[k].lr;
      make_window(ts.cfg, ts.lr_ring, step, args[k].lr, true, w);
      run(pass_of(ts.cfg, w, true), tensor_of(ts.cfg, args[k]));
    }
  };

  if (mode() == DeferredMode::dense) {
    std::vector<std::pair<uint32_t, int64_t>>& touched = buf.touched;
    touched.resize(n_ids);
    for (size_t j = 0; j < n_ids; ++j) touched[j] = {ids[j], int64_t(j)};
    if (!std::is_sorted(touched.begin(), touched.end())) std::sort(touched.begin(), touched.end());
    each_tensor([&](const Pass& pass, const Tensor& t) { run_dense(pass, t, rows, touched); });
    for (size_t j = 0; j < n_ids; ++j) cnt[ids[j]] = 0;
    last_step_ = step;
    all_current_ = true;
    return;
  }

  // The rows this step moves (paper Fig. 10 line 11): the touched ones and the untouched ones at 15 skips
  // (forced: 15 replayed moves and a zero-gradient current one), in ascending row order when the ids are.
  std::vector<uint32_t>& forced = buf.forced;
  forced.clear();
  rows_with_counter(cnt, rows, max_skips, forced);
  std::vector<Job>& jobs = buf.jobs;
  jobs.resize(n_ids + forced.size());
  size_t moves = forced.size() * (max_skips + 1), f = 0, next = 0;
  const bool ascending = std::is_sorted(ids, ids + n_ids);
  for (size_t j = 0; j < n_ids; ++j) {
    for (; ascending && f < forced.size() && forced[f] < ids[j]; ++f) jobs[next++] = Job{forced[f], 0, -1, max_skips};
    if (cnt[ids[j]] & ahead) continue;  // forward_rows_in_place moved it through this step already
    const int c = cnt[ids[j]] & 0x0F;
    jobs[next++] = Job{ids[j], 0, int64_t(j), c};
    moves += size_t(c) + 1;
  }
  for (; f < forced.size(); ++f) jobs[next++] = Job{forced[f], 0, -1, max_skips};
  jobs.resize(next);

  // Counters: moved rows (touched: bit 7 set; forced: at 15; moved ahead: bit 6) start again at 0, the
  // others count one more skip. (One unsigned compare covers them all, so the loop vectorizes.)
  for (size_t i = 0; i < rows; ++i) cnt[i] = cnt[i] >= max_skips ? uint8_t(0) : uint8_t(cnt[i] + 1);
  each_tensor([&](const Pass& pass, const Tensor& t) { run_jobs(pass, t, buf, moves); });
  last_step_ = step;
  all_current_ = rows == 0;
}

void HostAdam::flush(const TensorArgs* args) {
  if (all_current_ || last_step_ == 0) {
    all_current_ = true;
    return;
  }
  // A row with c pending skips catches up steps last-c+1 .. last: window entries 16-c .. 15, all zero
  // gradient, no current move.
  uint8_t* cnt = counters_.data();
  const size_t rows = counters_.size();
  HostAdamScratch::Buffers& buf = scratch_.get();
  std::vector<Job>& jobs = buf.jobs;
  jobs.clear();
  size_t moves = 0;
  for (size_t i = 0; i < rows; ++i) {
    if (cnt[i] == 0) continue;  // up to date
    if (cnt[i] & ahead)
      throw Error("HostAdam::flush: row " + std::to_string(i) +
                  " was moved ahead by forward_rows_in_place; take that step first");
    jobs.push_back(Job{uint32_t(i), 0, -1, cnt[i]});
    moves += cnt[i];
  }
  Window w;
  for (size_t k = 0; k < tensors_.size(); ++k) {
    const TensorState& ts = tensors_[k];
    make_window(ts.cfg, ts.lr_ring, last_step_, 0.f, false, w);
    TensorArgs a = args[k];
    a.grads = nullptr;
    a.out = nullptr;
    run_jobs(pass_of(ts.cfg, w, false), tensor_of(ts.cfg, a), buf, moves);
  }
  std::fill(counters_.begin(), counters_.end(), uint8_t(0));
  all_current_ = true;
}

void HostAdam::forward_rows(const TensorArgs* args, const uint32_t* ids, size_t n_ids, const int64_t* grad_index,
                            int step) const {
  check_next_step(step, "forward_rows");
  const size_t rows = counters_.size();
  for (size_t i = 0; i < n_ids; ++i)
    if (ids[i] >= rows)
      throw Error("HostAdam::forward_rows: id " + std::to_string(ids[i]) + " at position " + std::to_string(i) +
                  " is out of range (rows " + std::to_string(rows) + ")");
  // The same kernels as step(), run on private copies of the rows (Tensor::out set): the stored state is
  // only read.
  forward_moves(args, ids, n_ids, grad_index, step, false);
}

void HostAdam::forward_moves(const TensorArgs* args, const uint32_t* ids, size_t n_ids, const int64_t* grad_index,
                             int step, bool in_place) const {
  const uint8_t* cnt = counters_.data();
  HostAdamScratch::Buffers& buf = scratch_.get();
  std::vector<Job>& jobs = buf.jobs;
  jobs.resize(n_ids);
  size_t moves = 0;
  for (size_t i = 0; i < n_ids; ++i) {
    const int c = mode() == DeferredMode::dense ? 0 : cnt[ids[i]] & 0x0F;
    jobs[i] = Job{ids[i], uint32_t(i), grad_index ? grad_index[i] : int64_t(i), c};
    moves += size_t(c) + 1;
  }
  Window w;
  for (size_t k = 0; k < tensors_.size(); ++k) {
    const TensorState& ts = tensors_[k];
    make_window(ts.cfg, ts.lr_ring, step, args[k].lr, true, w);
    Tensor t = tensor_of(ts.cfg, args[k]);
    if (in_place) std::swap(t.out, t.copy);  // moved in place, and copied where out points (if it does)
    run_jobs(pass_of(ts.cfg, w, true), t, buf, moves);
  }
}

void HostAdam::forward_rows_in_place(const TensorArgs* args, const uint32_t* ids, size_t n_ids,
                                     const int64_t* grad_index, int step) {
  check_next_step(step, "forward_rows_in_place");
  if (mode() != DeferredMode::exact)
    throw Error("HostAdam::forward_rows_in_place: exact mode only (approx would close a different window)");
  const size_t rows = counters_.size();
  uint8_t* cnt = counters_.data();
  for (size_t j = 0; j < n_ids; ++j) {  // as step(): validated and marked serially, before any move
    const uint32_t id = ids[j];
    if (id >= rows || (cnt[id] & (0x80 | ahead))) {
      for (size_t i = 0; i < j; ++i) cnt[ids[i]] &= 0x0F;
      throw Error("HostAdam::forward_rows_in_place: id " + std::to_string(id) + " at position " + std::to_string(j) +
                  (id >= rows ? " is out of range (rows " + std::to_string(rows) + ")" : " is repeated or ahead"));
    }
    cnt[id] |= 0x80;
  }
  forward_moves(args, ids, n_ids, grad_index, step, true);
  for (size_t i = 0; i < n_ids; ++i) cnt[ids[i]] = ahead;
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

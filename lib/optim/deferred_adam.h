// Host-side Adam for the offloaded appearance parameters (GS-Scale §4.3; docs/offload.md, "One step"),
// with the paper's deferred optimizer update and parameter forwarding, parallelized with OpenMP.
//
// Layout: one row of `width` floats per Gaussian (e.g. opacity 1 + SH 48 = 49). params, exp_avg and
// exp_avg_sq are arrays of rows * width that the caller owns (mapped OpenCL host buffers): params float,
// the moments float or, with HostAdamConfig::moments fp16/bf16, 16-bit (uint16_t, optim/host_precision.h);
// HostAdam owns only the per-row skip counters (one byte per row, values 0..15: the paper's 4-bit counter).
// Gradients arrive compact: for the touched row ids[j], its gradient is grads[j*width .. j*width+width);
// every row not in ids has a zero gradient this step.
//
// The update of one row is the device's (optim/adam.h), evaluated in the same float order as cl/adam.cl:
//   m = b1 m + (1-b1) g;  v = b2 v + (1-b2) (g g);
//   p = p - step_size_t * (m / (sqrt(v) + eps_hat_t)),
//   step_size_t = float(lr_t sqrt(1 - b2^t) / (1 - b1^t)), eps_hat_t = float(eps sqrt(1 - b2^t)) (from double).
// One divide and one square root per float per move: what an exact replay costs.
//
// Modes:
//  - dense:  every row moves every step (untouched rows with g = 0). The reference; same bits as the
//            device kernel on the same inputs.
//  - exact:  a row with zero gradient is skipped and its counter incremented. When it is next touched,
//            or it is untouched with counter 15 (forced, paper Fig. 10 line 11), or flush() runs, the k
//            skipped zero-gradient moves are replayed with their own step numbers and learning rates,
//            then the current move is applied. Every move runs the same float operations on the same
//            values as dense, so exact == dense bit for bit (tests compare with ==). Replaying costs the
//            same arithmetic as dense but none of its memory traffic for skipped rows. A row whose
//            moments are still all +0 (never reached by a gradient) skips its replay: such moves leave
//            every bit as it is.
//  - approx: the paper's closed form (§4.3.1 Eq. 2-3, Fig. 10): m and v catch up as b1^k m, b2^k v and the
//            weight catches up by w_scale(k) * m / (sqrt(v) + eps), which is exact except that eps is
//            moved out of the sum (see deferred_adam.cpp for the derivation of the w_scale table).
//
// Learning rates: step() takes the lr of each step; HostAdam keeps the lr of the last 16 steps (a ring of
// 16 scalars, nothing per row), which is all a replay can need since no row waits more than 15 steps.
// So any schedule is replayed exactly. Steps must therefore be consecutive (t = previous + 1); after a
// flush() (or on a fresh object) the next step may be any t >= 1, e.g. when resuming from a checkpoint.
//
// Tensors sharing rows: one HostAdam may hold several tensors of the same rows (opacity, 1 float a row,
// and SH, 48: both are touched by the same views). They share the skip counters, so a call validates the
// ids, scans the counters and builds its job list once for all of them; each tensor keeps its own width,
// betas, eps, lr scale, moment storage and lr history, and moves exactly as a HostAdam of its own would
// (same bits: the counters of two such objects always agree).
//
// Scheduling (deferred_adam.cpp): the rows a call moves become a list of jobs (row, skipped steps,
// gradient row). Rows of 16 floats or more run one by one in row order; narrower rows (opacity) run in
// batches of about 32 floats so their replays vectorize across rows: in place where a batch of
// consecutive rows moves alike (a view's runs of rows), else grouped by skipped steps, which share every
// constant of their moves, and gathered. Dense mode streams over all rows in order.
//
// Threading: OpenMP, one parallel region per call, jobs handed out dynamically (a descheduled thread on a
// shared machine does not hold a fixed share); every row is read and written by exactly one thread and
// nothing is reduced across rows, so the results are the same bits for any thread count.
//
// 16-bit moments (fp16/bf16): each update widens the row's moments to fp32, runs the same row kernel
// (replays included) and rounds them back once, so the arithmetic is the fp32 one and only the stored
// moments are rounded. fp32 storage takes the row kernels on the arrays themselves.
//
// Instruction sets (host_adam_kernels.h): the kernels use AVX-512F, AVX2 or SSE2 when the CPU has them;
// every path gives identical bits (only +, -, *, / and sqrt, all correctly rounded, no FMA).
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "optim/host_precision.h"

namespace gss {

struct HostAdamConfig {
  float beta1 = 0.9f, beta2 = 0.999f, eps = 1e-15f;  // eps must be > 0 (a never-touched row has m = v = 0)
  uint32_t width = 1;                                // floats per row, >= 1
  DeferredMode mode = DeferredMode::exact;
  // Optional per-column factor on the step's lr (empty = 1 for every column), e.g. one row holding
  // [opacity | SH DC | SH rest] with their different learning rates. Column k uses lr_t * scale[k]
  // (in double). Leave empty to get the device kernel's bits for a tensor with a single lr.
  std::vector<double> column_lr_scale;
  // Storage of exp_avg and exp_avg_sq: fp32 (float arrays) or fp16/bf16 (uint16_t arrays).
  HostPrecision moments = HostPrecision::fp32;
};

// Buffers a HostAdam reuses from call to call (its job lists; deferred_adam.cpp): a fresh large allocation
// costs a page fault per 4 KB on first touch, measured at a third of a deferred step at 1M rows. A copy
// starts with buffers of its own.
class HostAdamScratch {
 public:
  struct Buffers;
  HostAdamScratch();
  HostAdamScratch(const HostAdamScratch&);
  HostAdamScratch& operator=(const HostAdamScratch&) { return *this; }
  ~HostAdamScratch();
  Buffers& get() const { return *buffers_; }

 private:
  std::unique_ptr<Buffers> buffers_;
};

class HostAdam {
 public:
  static constexpr uint8_t max_skips = 15;  // the paper's 4-bit counter

  // `rows` rows, all counters 0: one tensor, or several that share the rows (every config's mode must
  // be the same). Throws gss::Error on an invalid config.
  HostAdam(const HostAdamConfig& cfg, size_t rows);
  HostAdam(std::vector<HostAdamConfig> tensors, size_t rows);

  // One tensor's part of a call, tensors[k] for the k-th config: its arrays (params rows * width floats,
  // the moments in the config's storage), the step's gradient rows and lr, and where forward_rows
  // writes. Fields a call does not use are ignored.
  struct TensorArgs {
    float* params = nullptr;
    void* exp_avg = nullptr;
    void* exp_avg_sq = nullptr;
    const float* grads = nullptr;  // step, forward_rows: gradient rows of `width` floats
    float lr = 0.f;                // step, forward_rows
    float* out = nullptr;          // forward_rows: n_ids rows of `width` floats; forward_rows_in_place:
                                   // the same rows as moved, copied there (nullptr: not copied)
  };

  // Step t (1-based). ids: n_ids distinct row ids (< rows(), any order); tensors[k].grads: n_ids rows, row
  // j for ids[j]. Updates every tensor's params and moments in place according to the mode and advances
  // the counters. Throws gss::Error (before touching anything) on an out-of-range or repeated id, or a
  // non-consecutive step.
  void step(const TensorArgs* tensors, const uint32_t* ids, size_t n_ids, int step);
  void step(float* params, void* exp_avg, void* exp_avg_sq, const uint32_t* ids, const float* grads, size_t n_ids,
            int step, float lr) {
    const TensorArgs t{params, exp_avg, exp_avg_sq, grads, lr, nullptr};
    this->step(&t, ids, n_ids, step);
  }

  // Brings every pending row up to date through the last step taken (replays or closes its skipped
  // moves, no current move); all counters become 0. Run before densification, evaluation and saving.
  void flush(const TensorArgs* tensors);
  void flush(float* params, void* exp_avg, void* exp_avg_sq) {
    const TensorArgs t{params, exp_avg, exp_avg_sq, nullptr, 0.f, nullptr};
    flush(&t);
  }

  // Parameter forwarding (paper §4.3.3; docs/offload.md): the value each row ids[i] will have after step
  // `step`, written to tensors[k].out[i*width ..], without modifying params, moments or counters. Call it
  // before step(step, ...) (i.e. step == last_step() + 1, or any step when nothing is pending).
  // grad_index: for ids[i], the row of the tensors' grads holding its step gradient, or -1 for a zero
  // gradient; nullptr means grads row i belongs to ids[i] (the ids of step() itself). The ids need not be
  // distinct here. For a touched row the output is exactly what step() then writes. For an untouched
  // row it is the dense-equivalent value after `step` (replay of its pending moves plus a zero move): in
  // dense and exact mode the same bits a later update produces; in approx mode the closed form over a
  // shorter window, so a later catch-up may differ from it by the approximation's rounding.
  void forward_rows(const TensorArgs* tensors, const uint32_t* ids, size_t n_ids, const int64_t* grad_index,
                    int step) const;
  void forward_rows(const float* params, const void* exp_avg, const void* exp_avg_sq, const uint32_t* ids, size_t n_ids,
                    const int64_t* grad_index, const float* grads, int step, float lr, float* out) const {
    const TensorArgs t{
        const_cast<float*>(params), const_cast<void*>(exp_avg), const_cast<void*>(exp_avg_sq), grads, lr, out};
    forward_rows(&t, ids, n_ids, grad_index, step);
  }

  // Parameter forwarding that keeps its work (exact mode only): forward_rows' moves for the distinct rows
  // ids, applied in place, so that step(step, ...) does not replay them again. Each row is then current
  // through `step`: step() leaves it alone (its gradient, if any, is already in) and restarts its counter.
  // The same bits as forward_rows followed by step(): every row goes through the same moves in the same
  // order. Call step(step, ...) next (flush() refuses a row that is ahead of the last step).
  void forward_rows_in_place(const TensorArgs* tensors, const uint32_t* ids, size_t n_ids, const int64_t* grad_index,
                             int step);

  // Densification. resize: keeps the first min(old, new) counters, new rows start at 0 (a new row must
  // be up to date, e.g. freshly initialized moments). permute: new row i takes the counter of old row
  // src[i] (UINT32_MAX = new row, counter 0), so rows may be reordered, cloned or dropped without a flush
  // as long as the caller moves their params and moments the same way.
  void resize(size_t rows);
  void permute(const uint32_t* src, size_t new_rows);

  size_t rows() const { return counters_.size(); }
  size_t tensor_count() const { return tensors_.size(); }
  const HostAdamConfig& config(size_t tensor = 0) const { return tensors_[tensor].cfg; }
  uint32_t width(size_t tensor = 0) const { return config(tensor).width; }
  DeferredMode mode() const { return config().mode; }
  HostPrecision moment_storage(size_t tensor = 0) const { return config(tensor).moments; }
  int last_step() const { return last_step_; }  // 0 before the first step
  // Per row: skipped steps in bits 0-3; ahead (bit 6): forward_rows_in_place has moved it through the next step.
  const uint8_t* counters() const { return counters_.data(); }
  static constexpr uint8_t ahead = 0x40;
  bool pending() const;  // any row with skipped moves (a scan of the counters)

  // For tests: restrict the row kernels to a narrower instruction set (0 scalar, 1 SSE2, 2 AVX2,
  // 3 AVX-512F; the default is the widest the CPU has). All give the same bits; this lets a test prove it.
  static void set_simd_level(int level);

  static constexpr int ring = 16;  // steps of learning rates kept: max_skips + 1

 private:
  struct TensorState {
    HostAdamConfig cfg;
    float lr_ring[ring] = {};  // the lr of step s at [s % ring]
  };
  void check_next_step(int step, const char* what) const;
  // forward_rows' moves of the rows ids (their skips from the counters): on the rows (in_place) or on
  // copies in tensors[k].out.
  void forward_moves(const TensorArgs* tensors, const uint32_t* ids, size_t n_ids, const int64_t* grad_index, int step,
                     bool in_place) const;

  std::vector<TensorState> tensors_;
  std::vector<uint8_t> counters_;  // low 4 bits: skipped steps; bit 6: ahead; bit 7 marks "touched" in a call
  int last_step_ = 0;
  bool all_current_ = true;  // every counter is 0 (fresh, after flush or in dense mode)
  HostAdamScratch scratch_;  // used by every call, forward_rows too: calls on one object never overlap
};

}  // namespace gss

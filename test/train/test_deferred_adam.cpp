// Host Adam with deferred updates (lib/optim/deferred_adam.h): exact deferral against dense (same bits),
// dense against the float64 reference, the paper's approx restoration's drift, forwarding, counters,
// tiny gradients, determinism across thread counts and instruction sets. Its speed is measured by
// `gsscale-bench host-adam` (docs/benchmarks.md), not here.
#include <catch2/catch.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "gsscale/errors.h"
#include "optim/deferred_adam.h"
#include "reference/adam_ref.h"

using namespace gss;

namespace {

// One optimizer's state arrays, rows * width each.
struct State {
  std::vector<float> p, m, v;
  State(size_t rows, uint32_t width, uint32_t seed) : p(rows * width), m(rows * width, 0.f), v(rows * width, 0.f) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> n01(0.f, 1.f);
    for (float& x : p) x = n01(rng);
  }
};

// A reproducible sparse gradient sequence over `rows` rows. Each row has a touch pattern:
//   0 never touched, 1 every step, 2..4 Bernoulli 1% / 5% / 30%, 5 bursts (touched for 20 steps,
//   then silent for 400: long zero stretches), 6 touched only every 16th..40th step (saturation).
// The gradients are normal with a per-row scale; `tiny` scales them to 1e-30 (denormal g^2). With block
// b > 1, runs of b consecutive rows share one pattern and one draw, as a view's rows in Morton order do.
struct TouchPlan {
  size_t rows;
  uint32_t width;
  size_t block;
  bool tiny = false;
  float tiny_scale = 1e-30f;
  std::vector<int> kind;
  std::vector<float> scale;
  std::mt19937 rng;

  TouchPlan(size_t rows_, uint32_t width_, uint32_t seed, bool tiny_ = false, size_t block_ = 1)
      : rows(rows_), width(width_), block(block_), tiny(tiny_), kind(rows_), scale(rows_), rng(seed) {
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (size_t i = 0; i < rows; ++i) {
      kind[i] = int((i / block) % 7);
      scale[i] = std::pow(10.f, -4.f + 4.f * u(rng));  // 1e-4 .. 1
    }
  }

  // The ids touched at step t (sorted, distinct) and their compact gradients.
  void make(int t, std::vector<uint32_t>& ids, std::vector<float>& grads) {
    ids.clear();
    grads.clear();
    std::uniform_real_distribution<float> u(0.f, 1.f);
    std::normal_distribution<float> n01(0.f, 1.f);
    bool on = false;
    for (size_t i = 0; i < rows; ++i) {
      // A draw per row, or per block at its first row.
      const int key = int(i / block);
      if (i % block == 0) {
        switch (kind[i]) {
          case 0: on = false; break;
          case 1: on = true; break;
          case 2: on = u(rng) < 0.01f; break;
          case 3: on = u(rng) < 0.05f; break;
          case 4: on = u(rng) < 0.30f; break;
          case 5: on = ((t + key * 37) % 420) < 20; break;
          case 6: on = ((t + key) % (16 + key % 25)) == 0; break;
        }
      }
      if (!on) continue;
      ids.push_back(uint32_t(i));
      for (uint32_t k = 0; k < width; ++k) grads.push_back((tiny ? tiny_scale : scale[i]) * n01(rng));
    }
  }
};

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

bool all_finite(const std::vector<float>& a) {
  return std::all_of(a.begin(), a.end(), [](float x) { return std::isfinite(x); });
}

// Row i of the result is row src[i] of x (rows of `width` elements): what densification does to the arrays.
template <typename T>
std::vector<T> moved_rows(const std::vector<T>& x, const std::vector<uint32_t>& src, size_t width) {
  std::vector<T> out(src.size() * width);
  for (size_t i = 0; i < src.size(); ++i)
    std::copy(x.begin() + std::ptrdiff_t(src[i] * width), x.begin() + std::ptrdiff_t((src[i] + 1) * width),
              out.begin() + std::ptrdiff_t(i * width));
  return out;
}

HostAdamConfig config(uint32_t width, DeferredMode mode) {
  HostAdamConfig c;
  c.width = width;
  c.mode = mode;
  return c;
}

// lr of step t: constant, or (schedule) an exponential decay to 0.01x over 10k steps, which makes every
// replayed move use a different lr.
float lr_of(int t, bool schedule) {
  const float lr0 = 1e-2f;
  return schedule ? float(lr0 * std::pow(0.01, double(t) / 10000.0)) : lr0;
}

}  // namespace

TEST_CASE("deferred exact equals dense bit for bit over 10k sparse steps", "[train][optim][stability]") {
  const bool schedule = GENERATE(false, true);
  const size_t rows = 210;
  const uint32_t width = 13;  // one AVX2 vector + a 5-float tail (SSE2: three vectors + 1)
  const int steps = 10000;
  State dense(rows, width, 7), exact(rows, width, 7);
  HostAdam ad(config(width, DeferredMode::dense), rows), ae(config(width, DeferredMode::exact), rows);
  TouchPlan plan(rows, width, 11);
  std::vector<uint32_t> ids;
  std::vector<float> grads;
  size_t forced = 0, mismatched_current_rows = 0;
  for (int t = 1; t <= steps; ++t) {
    plan.make(t, ids, grads);
    // Rows that will be forced this step: untouched with 15 pending skips.
    for (size_t i = 0; i < rows; ++i)
      if (ae.counters()[i] == HostAdam::max_skips && !std::binary_search(ids.begin(), ids.end(), uint32_t(i)))
        ++forced;
    const float lr = lr_of(t, schedule);
    ad.step(dense.p.data(), dense.m.data(), dense.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    ae.step(exact.p.data(), exact.m.data(), exact.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    // Every row whose counter is 0 is up to date and must hold the dense bits now.
    for (size_t i = 0; i < rows; ++i) {
      if (ae.counters()[i] != 0) continue;
      const size_t o = i * width;
      if (std::memcmp(&exact.p[o], &dense.p[o], width * 4) || std::memcmp(&exact.m[o], &dense.m[o], width * 4) ||
          std::memcmp(&exact.v[o], &dense.v[o], width * 4))
        ++mismatched_current_rows;
    }
    if (t == steps / 2) ae.flush(exact.p.data(), exact.m.data(), exact.v.data());  // a mid-run flush too
  }
  CHECK(mismatched_current_rows == 0);
  CHECK(forced > 1000);  // never-touched rows are forced every 16th step
  CHECK(ae.pending());
  ae.flush(exact.p.data(), exact.m.data(), exact.v.data());
  CHECK_FALSE(ae.pending());
  CHECK(same_bits(exact.p, dense.p));
  CHECK(same_bits(exact.m, dense.m));
  CHECK(same_bits(exact.v, dense.v));
  CHECK(all_finite(exact.p));
}

// The case above runs 13-float rows, which go through the kernels three to a run. Opacity rows (1 float)
// are gathered 32 to a run by skip count, or run in place where 32 consecutive rows move alike (in the
// runs of 40 rows), SH rows (48) run alone and in place: both against dense, with the ids in shuffled
// order every other step (any order is allowed), compared whole after a flush every 97 steps (a wrong bit
// anywhere stays in the state until then).
TEST_CASE("deferred exact equals dense bit for bit on one-float and wide rows", "[train][optim][stability]") {
  const uint32_t width = GENERATE(1u, 48u);
  const size_t block = GENERATE(1u, 40u);
  const size_t rows = width == 1 ? 1500 : 150;
  const int steps = 2000;
  State dense(rows, width, 7), exact(rows, width, 7);
  HostAdam ad(config(width, DeferredMode::dense), rows), ae(config(width, DeferredMode::exact), rows);
  TouchPlan plan(rows, width, 11, false, block);
  std::mt19937 shuffle_rng(3);
  std::vector<uint32_t> ids, order;
  std::vector<float> grads, shuffled;
  int flushes = 0, flushes_unlike_dense = 0;
  for (int t = 1; t <= steps; ++t) {
    plan.make(t, ids, grads);
    if (t % 2) {
      order.resize(ids.size());
      for (size_t j = 0; j < order.size(); ++j) order[j] = uint32_t(j);
      std::shuffle(order.begin(), order.end(), shuffle_rng);
      std::vector<uint32_t> ids_in_order(ids.size());
      shuffled.resize(grads.size());
      for (size_t j = 0; j < order.size(); ++j) {
        ids_in_order[j] = ids[order[j]];
        std::copy_n(&grads[size_t(order[j]) * width], width, &shuffled[j * width]);
      }
      ids.swap(ids_in_order);
      grads.swap(shuffled);
    }
    const float lr = lr_of(t, true);
    ad.step(dense.p.data(), dense.m.data(), dense.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    ae.step(exact.p.data(), exact.m.data(), exact.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    if (t % 97 && t != steps) continue;
    ae.flush(exact.p.data(), exact.m.data(), exact.v.data());
    ++flushes;
    if (!same_bits(exact.p, dense.p) || !same_bits(exact.m, dense.m) || !same_bits(exact.v, dense.v))
      ++flushes_unlike_dense;
  }
  CHECK(flushes == steps / 97 + 1);
  CHECK(flushes_unlike_dense == 0);
}

TEST_CASE("dense host Adam follows the float64 reference", "[train][optim]") {
  const size_t rows = 70;
  const uint32_t width = 13;
  const int steps = 10000;
  State st(rows, width, 3);
  std::vector<double> rp(st.p.begin(), st.p.end()), rm(rows * width, 0.0), rv(rows * width, 0.0),
      rg(rows * width);
  HostAdam a(config(width, DeferredMode::dense), rows);
  TouchPlan plan(rows, width, 5);
  std::vector<uint32_t> ids;
  std::vector<float> grads;
  ref::Adam ra;
  ra.lr = double(lr_of(1, false));
  for (int t = 1; t <= steps; ++t) {
    plan.make(t, ids, grads);
    std::fill(rg.begin(), rg.end(), 0.0);
    for (size_t j = 0; j < ids.size(); ++j)
      for (uint32_t k = 0; k < width; ++k) rg[ids[j] * width + k] = grads[j * width + k];
    a.step(st.p.data(), st.m.data(), st.v.data(), ids.data(), grads.data(), ids.size(), t, lr_of(t, false));
    ref::adam_step(rp, rm, rv, rg, ra, t);
  }
  // The weight moves by up to lr per step; measure its error against the total distance travelled
  // (float rounding of 10k moves accumulates like a random walk).
  double max_err = 0.0;
  for (size_t i = 0; i < rp.size(); ++i) max_err = std::max(max_err, std::abs(double(st.p[i]) - rp[i]));
  INFO("max |p - p_ref| after 10k steps: " << max_err);
  std::printf("[hadam] dense vs float64: max |dp| = %.3g (lr 1e-2, 10k steps)\n", max_err);
  CHECK(max_err < 1e-4);
}

TEST_CASE("deferred approx drift against exact is bounded", "[train][optim][stability]") {
  const size_t rows = 210;
  const uint32_t width = 13;
  const int steps = 10000;
  State ex(rows, width, 7), ap(rows, width, 7);
  HostAdam ae(config(width, DeferredMode::exact), rows), aa(config(width, DeferredMode::approx), rows);
  TouchPlan plan(rows, width, 11);
  std::vector<uint32_t> ids;
  std::vector<float> grads;
  bool every_step_rows_equal = true;
  for (int t = 1; t <= steps; ++t) {
    plan.make(t, ids, grads);
    ae.step(ex.p.data(), ex.m.data(), ex.v.data(), ids.data(), grads.data(), ids.size(), t, lr_of(t, false));
    aa.step(ap.p.data(), ap.m.data(), ap.v.data(), ids.data(), grads.data(), ids.size(), t, lr_of(t, false));
    // Rows touched every step (kind 1) never skip: approx with k = 0 is the dense move, same bits.
    for (size_t i = 1; i < rows; i += 7)
      if (std::memcmp(&ex.p[i * width], &ap.p[i * width], width * 4)) every_step_rows_equal = false;
  }
  CHECK(every_step_rows_equal);
  ae.flush(ex.p.data(), ex.m.data(), ex.v.data());
  aa.flush(ap.p.data(), ap.m.data(), ap.v.data());
  // Drift relative to max(|p|, 1) (weights start ~N(0, 1) and travel up to ~lr per step): the
  // approximation's rounding, since eps = 1e-15 is far below sqrt(v-hat) for these gradients (>= 1e-4
  // scale). For scale, dense float32 itself is ~2e-5 from the float64 reference on this sequence.
  double max_rel = 0.0, max_abs = 0.0, max_rel_m = 0.0;
  for (size_t i = 0; i < ex.p.size(); ++i) {
    const double d = std::abs(double(ap.p[i]) - double(ex.p[i]));
    max_abs = std::max(max_abs, d);
    max_rel = std::max(max_rel, d / std::max(std::abs(double(ex.p[i])), 1.0));
    if (ex.m[i] != 0.f)
      max_rel_m = std::max(max_rel_m, std::abs(double(ap.m[i]) - double(ex.m[i])) / std::abs(double(ex.m[i])));
  }
  std::printf("[hadam] approx vs exact after 10k steps: max |dp| = %.3g, max |dp|/max(|p|,1) = %.3g, "
              "max rel dm = %.3g\n", max_abs, max_rel, max_rel_m);
  CHECK(all_finite(ap.p));
  CHECK(max_abs < 1e-4);
  CHECK(max_rel < 1e-4);
  CHECK(max_rel_m < 1e-4);
}

TEST_CASE("forward_rows gives what step then writes", "[train][optim]") {
  const DeferredMode mode = GENERATE(DeferredMode::dense, DeferredMode::exact, DeferredMode::approx);
  const uint32_t width = GENERATE(13u, 1u, 48u);  // batched three and 32 to a run, and alone
  const size_t block = GENERATE(1u, 35u);         // runs of 35 rows: one-float rows also in place, 32 to a run
  const size_t rows = 140;
  State st(rows, width, 1), dense(rows, width, 1);
  HostAdam a(config(width, mode), rows), ad(config(width, DeferredMode::dense), rows);
  TouchPlan plan(rows, width, 2, false, block);
  std::vector<uint32_t> ids, all(rows);
  std::vector<float> grads, fwd, fwd_all(rows * width);
  std::vector<int64_t> gidx(rows);
  for (size_t i = 0; i < rows; ++i) all[i] = uint32_t(i);
  size_t touched_mismatch = 0, untouched_mismatch = 0;
  for (int t = 1; t <= 600; ++t) {
    plan.make(t, ids, grads);
    const float lr = lr_of(t, true);
    fwd.assign(ids.size() * width, 0.f);
    const std::vector<float> before = st.p;
    a.forward_rows(st.p.data(), st.m.data(), st.v.data(), ids.data(), ids.size(), nullptr, grads.data(), t, lr,
                   fwd.data());
    // Every row (the next view's visible set can be anything), with its gradient row or -1.
    std::fill(gidx.begin(), gidx.end(), -1);
    for (size_t j = 0; j < ids.size(); ++j) gidx[ids[j]] = int64_t(j);
    a.forward_rows(st.p.data(), st.m.data(), st.v.data(), all.data(), rows, gidx.data(), grads.data(), t, lr,
                   fwd_all.data());
    REQUIRE(same_bits(before, st.p));  // forwarding does not touch the stored state
    a.step(st.p.data(), st.m.data(), st.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    ad.step(dense.p.data(), dense.m.data(), dense.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    for (size_t j = 0; j < ids.size(); ++j) {
      if (std::memcmp(&fwd[j * width], &st.p[ids[j] * width], width * 4)) ++touched_mismatch;
      if (std::memcmp(&fwd_all[ids[j] * width], &fwd[j * width], width * 4)) ++touched_mismatch;
    }
    // Untouched rows: the dense value after step t (exact and dense modes: bit for bit).
    if (mode != DeferredMode::approx)
      for (size_t i = 0; i < rows; ++i)
        if (std::memcmp(&fwd_all[i * width], &dense.p[i * width], width * 4)) ++untouched_mismatch;
  }
  CHECK(touched_mismatch == 0);
  CHECK(untouched_mismatch == 0);
}

// Exact mode's forwarding in place (HostAdam::forward_rows_in_place, what the gsscale step uses): the next
// view's rows are moved through the pending step before it is taken, and step() leaves them alone. The
// forwarded values must be forward_rows' own, and the state, brought up to date, that of forward_rows
// followed by step().
TEST_CASE("forward_rows_in_place and step give forward_rows' values and step's bits", "[train][optim]") {
  const uint32_t width = GENERATE(13u, 1u, 48u);
  const size_t block = GENERATE(1u, 35u);
  const size_t rows = 140;
  State st(rows, width, 1), ref(rows, width, 1);
  HostAdam a(config(width, DeferredMode::exact), rows), r(config(width, DeferredMode::exact), rows);
  TouchPlan plan(rows, width, 2, false, block), next_plan(rows, width, 9, false, block);
  std::vector<uint32_t> ids, next;
  std::vector<float> grads, next_grads, fwd, fwd_ref, copied;
  std::vector<int64_t> gidx;
  size_t forwarded_mismatch = 0, copied_mismatch = 0, state_mismatch = 0, rows_ahead = 0;
  for (int t = 1; t <= 600; ++t) {
    plan.make(t, ids, grads);
    next_plan.make(t, next, next_grads);  // the next view's rows (only the ids are used)
    const float lr = lr_of(t, true);
    gidx.assign(next.size(), -1);
    for (size_t i = 0, j = 0; i < next.size(); ++i) {
      while (j < ids.size() && ids[j] < next[i]) ++j;
      if (j < ids.size() && ids[j] == next[i]) gidx[i] = int64_t(j);
    }
    fwd_ref.assign(next.size() * width, 0.f);
    r.forward_rows(ref.p.data(), ref.m.data(), ref.v.data(), next.data(), next.size(), gidx.data(), grads.data(), t, lr,
                   fwd_ref.data());
    // On odd steps the moved rows are also copied out, as the gsscale step stages them.
    copied.assign(next.size() * width, std::nanf(""));
    const HostAdam::TensorArgs args{st.p.data(),  st.m.data(), st.v.data(),
                                    grads.data(), lr,          t % 2 ? copied.data() : nullptr};
    a.forward_rows_in_place(&args, next.data(), next.size(), gidx.data(), t);
    for (size_t i = 0; i < next.size(); ++i) {
      rows_ahead += (a.counters()[next[i]] & HostAdam::ahead) != 0;
      if (std::memcmp(&st.p[next[i] * width], &fwd_ref[i * width], width * 4)) ++forwarded_mismatch;
      if (t % 2 && std::memcmp(&copied[i * width], &fwd_ref[i * width], width * 4)) ++copied_mismatch;
    }
    a.step(st.p.data(), st.m.data(), st.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    r.step(ref.p.data(), ref.m.data(), ref.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    if (t % 97 == 0) {  // both brought up to date now and then: the same state
      a.flush(st.p.data(), st.m.data(), st.v.data());
      r.flush(ref.p.data(), ref.m.data(), ref.v.data());
      state_mismatch += !same_bits(st.p, ref.p) || !same_bits(st.m, ref.m) || !same_bits(st.v, ref.v);
    }
  }
  a.flush(st.p.data(), st.m.data(), st.v.data());
  r.flush(ref.p.data(), ref.m.data(), ref.v.data());
  CHECK(rows_ahead > 600);
  CHECK(forwarded_mismatch == 0);
  CHECK(copied_mismatch == 0);
  CHECK(state_mismatch == 0);
  CHECK(same_bits(st.p, ref.p));
  CHECK(same_bits(st.m, ref.m));
  CHECK(same_bits(st.v, ref.v));
}

TEST_CASE("forward_rows_in_place refuses approx and dense mode, repeated ids and a flush before the step",
          "[train][optim]") {
  const size_t rows = 8;
  State st(rows, 3, 1);
  std::vector<float> grads(3, 0.1f);
  const std::vector<uint32_t> one = {2}, twice = {1, 1};
  const HostAdam::TensorArgs args{st.p.data(), st.m.data(), st.v.data(), grads.data(), 1e-3f, nullptr};
  for (const DeferredMode mode : {DeferredMode::approx, DeferredMode::dense}) {
    HostAdam h(config(3, mode), rows);
    CHECK_THROWS_WITH(h.forward_rows_in_place(&args, one.data(), 1, nullptr, 1), Catch::Contains("exact mode only"));
  }
  HostAdam h(config(3, DeferredMode::exact), rows);
  CHECK_THROWS_WITH(h.forward_rows_in_place(&args, twice.data(), 2, nullptr, 1), Catch::Contains("repeated"));
  CHECK(h.counters()[1] == 0);  // refused before any change
  h.step(st.p.data(), st.m.data(), st.v.data(), one.data(), grads.data(), 1, 1, 1e-3f);
  h.forward_rows_in_place(&args, one.data(), 1, nullptr, 2);
  CHECK(h.counters()[2] == HostAdam::ahead);
  CHECK_THROWS_WITH(h.flush(st.p.data(), st.m.data(), st.v.data()), Catch::Contains("take that step first"));
}

TEST_CASE("tiny and zero gradients over long stretches stay finite with eps 1e-15", "[train][optim][stability]") {
  const size_t rows = 140;
  const uint32_t width = 9;
  State d(rows, width, 4), e(rows, width, 4), x(rows, width, 4);
  HostAdam ad(config(width, DeferredMode::dense), rows), ae(config(width, DeferredMode::exact), rows),
      ax(config(width, DeferredMode::approx), rows);
  // |g| ~ 1e-30: g^2 is below float's range (v = 0, m tiny); 1e-18: v denormal; 1e-15: sqrt(v-hat) ~ eps,
  // where the paper's approximation is weakest.
  const float tiny = GENERATE(1e-30f, 1e-18f, 1e-15f);
  TouchPlan plan(rows, width, 9, /*tiny=*/true);
  plan.tiny_scale = tiny;
  std::vector<uint32_t> ids;
  std::vector<float> grads;
  for (int t = 1; t <= 5000; ++t) {
    plan.make(t, ids, grads);
    ad.step(d.p.data(), d.m.data(), d.v.data(), ids.data(), grads.data(), ids.size(), t, 1e-2f);
    ae.step(e.p.data(), e.m.data(), e.v.data(), ids.data(), grads.data(), ids.size(), t, 1e-2f);
    ax.step(x.p.data(), x.m.data(), x.v.data(), ids.data(), grads.data(), ids.size(), t, 1e-2f);
  }
  ae.flush(e.p.data(), e.m.data(), e.v.data());
  ax.flush(x.p.data(), x.m.data(), x.v.data());
  CHECK(all_finite(d.p));
  CHECK(all_finite(d.m));
  CHECK(all_finite(d.v));
  CHECK(all_finite(x.p));
  CHECK(all_finite(x.m));
  CHECK(all_finite(x.v));
  CHECK(same_bits(e.p, d.p));
  CHECK(same_bits(e.m, d.m));
  CHECK(same_bits(e.v, d.v));
  // Approx against dense here: it must stay finite; its weights differ by a fraction of the distance
  // travelled. Measured: 0 at 1e-30 (nothing moves), ~7% of the travel at 1e-18 and 1e-15, where
  // sqrt(v-hat) ~ eps and dropping eps from the catch-up sum (paper Eq. 3) is no longer negligible.
  double max_abs = 0.0, max_travel = 0.0;
  const State p0(rows, width, 4);
  for (size_t i = 0; i < d.p.size(); ++i) {
    max_abs = std::max(max_abs, std::abs(double(x.p[i]) - double(d.p[i])));
    max_travel = std::max(max_travel, std::abs(double(d.p[i]) - double(p0.p[i])));
  }
  std::printf("[hadam] tiny gradients (%.0e), approx vs dense after 5k steps: max |dp| = %.3g "
              "(dense max travel %.3g)\n", double(tiny), max_abs, max_travel);
  CHECK(max_abs <= 0.15 * max_travel + 1e-6);
}

TEST_CASE("skip counters saturate at 15, force an update and reset when touched", "[train][optim][stability]") {
  const uint32_t width = 3;
  State s(4, width, 1), d(4, width, 1);
  HostAdam a(config(width, DeferredMode::exact), 4), ad(config(width, DeferredMode::dense), 4);
  const uint32_t id0 = 0, id2 = 2;
  const float g[3] = {0.5f, -1.f, 2.f};
  auto step = [&](int t, const uint32_t* ids, size_t n) {
    a.step(s.p.data(), s.m.data(), s.v.data(), ids, g, n, t, 1e-2f);
    ad.step(d.p.data(), d.m.data(), d.v.data(), ids, g, n, t, 1e-2f);
  };
  step(1, &id0, 1);
  CHECK(a.counters()[0] == 0);
  CHECK(a.counters()[1] == 1);
  for (int t = 2; t <= 16; ++t) {
    const std::vector<float> p_before = s.p;
    step(t, nullptr, 0);
    CHECK(a.counters()[0] == uint8_t(t - 1));
    CHECK(std::memcmp(&p_before[0], &s.p[0], width * 4) == 0);  // skipped: not written
    if (t == 15) CHECK(a.counters()[1] == 15);  // rows never touched count from step 1
  }
  CHECK(a.counters()[0] == 15);
  CHECK(a.counters()[1] == 0);  // untouched at step 16 with 15 pending: forced
  CHECK(std::memcmp(&s.p[width], &d.p[width], width * 4) == 0);
  step(17, nullptr, 0);  // row 0 now: 15 pending + untouched: forced (16 moves), counter back to 0
  CHECK(a.counters()[0] == 0);
  CHECK(a.counters()[1] == 1);
  CHECK(std::memcmp(&s.p[0], &d.p[0], width * 4) == 0);
  CHECK(std::memcmp(&s.m[0], &d.m[0], width * 4) == 0);
  step(18, nullptr, 0);
  step(19, &id2, 1);  // touched: reset; others count on
  CHECK(a.counters()[2] == 0);
  CHECK(a.counters()[0] == 2);
  a.flush(s.p.data(), s.m.data(), s.v.data());
  CHECK(same_bits(s.p, d.p));
  CHECK(same_bits(s.v, d.v));
}

TEST_CASE("host Adam gives the same bits for any thread count and instruction set", "[train][optim]") {
  const DeferredMode mode = GENERATE(DeferredMode::dense, DeferredMode::exact, DeferredMode::approx);
  // Big enough that every parallel loop really runs on several threads (see parallel_worth()); one-float
  // rows are gathered into runs, wide ones are not.
  const uint32_t width = GENERATE(49u, 1u);
  const size_t rows = width == 1 ? 70000 : 6000;
  auto run = [&](int threads, int simd) {
    omp_set_num_threads(threads);
    HostAdam::set_simd_level(simd);
    State st(rows, width, 5);
    HostAdam a(config(width, mode), rows);
    TouchPlan plan(rows, width, 6);
    std::vector<uint32_t> ids;
    std::vector<float> grads;
    for (int t = 1; t <= 40; ++t) {  // > 16: forced updates happen
      plan.make(t, ids, grads);
      a.step(st.p.data(), st.m.data(), st.v.data(), ids.data(), grads.data(), ids.size(), t, lr_of(t, true));
    }
    a.flush(st.p.data(), st.m.data(), st.v.data());
    return st;
  };
  const State base = run(1, 0);  // one thread, scalar
  for (int simd = 0; simd <= 3; ++simd)
    for (int threads = 1; threads <= 2; ++threads) {
      INFO("threads " << threads << ", simd level " << simd);
      const State other = run(threads, simd);
      CHECK(same_bits(base.p, other.p));
      CHECK(same_bits(base.m, other.m));
      CHECK(same_bits(base.v, other.v));
    }
  HostAdam::set_simd_level(3);  // clamped to the widest this CPU has
  omp_set_num_threads(omp_get_num_procs());
}

TEST_CASE("tensors sharing rows move as host Adams of their own, bit for bit", "[train][optim]") {
  // Opacity-like (1 float, its own lr) and SH-like (13 floats, a column lr scale, other betas, 16-bit
  // moments) over the same rows: one HostAdam with both against one HostAdam each, through steps with
  // forced rows, forwarding of every row, a flush, a permutation and a final flush. The separate ones get
  // every id list in descending order (any order is allowed), so none of their rows lie next to each other
  // in a job list: they run the gathered and per-row paths, the shared one the in-place stretches.
  const DeferredMode mode = GENERATE(DeferredMode::dense, DeferredMode::exact, DeferredMode::approx);
  const size_t rows = 200;
  HostAdamConfig narrow = config(1, mode), wide = config(13, mode);
  wide.beta1 = 0.8f;
  wide.beta2 = 0.99f;
  wide.eps = 1e-8f;
  wide.moments = HostPrecision::bf16;
  wide.column_lr_scale.assign(13, 0.05);
  wide.column_lr_scale[0] = 1.0;
  HostAdam both({narrow, wide}, rows), a(narrow, rows), b(wide, rows);
  REQUIRE(both.tensor_count() == 2);
  REQUIRE(both.width(1) == 13);
  State sa(rows, 1, 3), sb(rows, 13, 4), ta = sa, tb = sb;
  std::vector<uint16_t> bm(rows * 13, 0), bv(rows * 13, 0), tbm = bm, tbv = bv;
  TouchPlan plan(rows, 14, 5, false, 20);  // gradient rows of 14 floats: the narrow tensor's 1, the wide one's 13
  std::vector<uint32_t> ids, rids, all(rows), rall(rows);
  std::vector<float> g14, ga, gb, rga, rgb, fa, fb, fta(rows), ftb(rows * 13);
  for (size_t i = 0; i < rows; ++i) all[i] = uint32_t(i), rall[i] = uint32_t(rows - 1 - i);
  std::vector<int64_t> gidx(rows), rgidx(rows);
  auto args = [&](State& s, void* m, void* v, const std::vector<float>& g, float lr, float* out) {
    return HostAdam::TensorArgs{s.p.data(), m, v, g.data(), lr, out};
  };
  size_t forward_mismatch = 0;
  for (int t = 1; t <= 700; ++t) {
    plan.make(t, ids, g14);
    ga.resize(ids.size());
    gb.resize(ids.size() * 13);
    for (size_t j = 0; j < ids.size(); ++j) {
      ga[j] = g14[j * 14];
      std::copy(g14.begin() + std::ptrdiff_t(j * 14 + 1), g14.begin() + std::ptrdiff_t(j * 14 + 14),
                gb.begin() + std::ptrdiff_t(j * 13));
    }
    // The separate objects' ids, gradients and forwarded rows in descending order.
    const size_t n = ids.size();
    rids.assign(ids.rbegin(), ids.rend());
    rga.assign(ga.rbegin(), ga.rend());
    rgb.resize(gb.size());
    for (size_t j = 0; j < n; ++j) std::copy_n(&gb[(n - 1 - j) * 13], 13, &rgb[j * 13]);
    const float lr_a = 5e-2f, lr_b = lr_of(t, true);
    std::fill(gidx.begin(), gidx.end(), -1);
    for (size_t j = 0; j < n; ++j) gidx[ids[j]] = int64_t(j);
    for (size_t i = 0; i < rows; ++i) rgidx[i] = gidx[rall[i]] < 0 ? -1 : int64_t(n - 1) - gidx[rall[i]];
    fa.assign(rows, 0.f);
    fb.assign(rows * 13, 0.f);
    const HostAdam::TensorArgs fwd[2] = {args(sa, sa.m.data(), sa.v.data(), ga, lr_a, fa.data()),
                                         args(sb, bm.data(), bv.data(), gb, lr_b, fb.data())};
    both.forward_rows(fwd, all.data(), rows, gidx.data(), t);
    a.forward_rows(ta.p.data(), ta.m.data(), ta.v.data(), rall.data(), rows, rgidx.data(), rga.data(), t, lr_a,
                   fta.data());
    b.forward_rows(tb.p.data(), tbm.data(), tbv.data(), rall.data(), rows, rgidx.data(), rgb.data(), t, lr_b,
                   ftb.data());
    for (size_t i = 0; i < rows; ++i)
      forward_mismatch += std::memcmp(&fa[rall[i]], &fta[i], 4) != 0 ||
                          std::memcmp(&fb[rall[i] * 13], &ftb[i * 13], 13 * 4) != 0;
    const HostAdam::TensorArgs st[2] = {args(sa, sa.m.data(), sa.v.data(), ga, lr_a, nullptr),
                                        args(sb, bm.data(), bv.data(), gb, lr_b, nullptr)};
    both.step(st, ids.data(), n, t);
    a.step(ta.p.data(), ta.m.data(), ta.v.data(), rids.data(), rga.data(), n, t, lr_a);
    b.step(tb.p.data(), tbm.data(), tbv.data(), rids.data(), rgb.data(), n, t, lr_b);
    REQUIRE(std::equal(both.counters(), both.counters() + rows, a.counters()));
    if (t == 250) {  // a flush in the middle
      both.flush(st);
      a.flush(ta.p.data(), ta.m.data(), ta.v.data());
      b.flush(tb.p.data(), tbm.data(), tbv.data());
    }
    if (t == 400) {  // densification with rows pending: rows cloned and reordered, arrays moved alike
      std::vector<uint32_t> src(rows);
      for (size_t i = 0; i < rows; ++i) src[i] = i % 2 ? uint32_t(rows - 1 - i) : uint32_t(i / 2);
      for (auto* x : {&sa.p, &sa.m, &sa.v, &ta.p, &ta.m, &ta.v}) *x = moved_rows(*x, src, 1);
      for (auto* x : {&sb.p, &tb.p}) *x = moved_rows(*x, src, 13);
      for (auto* x : {&bm, &bv, &tbm, &tbv}) *x = moved_rows(*x, src, 13);
      both.permute(src.data(), rows);
      a.permute(src.data(), rows);
      b.permute(src.data(), rows);
      REQUIRE(both.pending() == (mode != DeferredMode::dense));
    }
  }
  const HostAdam::TensorArgs last[2] = {args(sa, sa.m.data(), sa.v.data(), ga, 0.f, nullptr),
                                        args(sb, bm.data(), bv.data(), gb, 0.f, nullptr)};
  both.flush(last);
  a.flush(ta.p.data(), ta.m.data(), ta.v.data());
  b.flush(tb.p.data(), tbm.data(), tbv.data());
  CHECK(forward_mismatch == 0);
  CHECK(same_bits(sa.p, ta.p));
  CHECK(same_bits(sa.m, ta.m));
  CHECK(same_bits(sa.v, ta.v));
  CHECK(same_bits(sb.p, tb.p));
  CHECK(bm == tbm);
  CHECK(bv == tbv);
  CHECK(all_finite(sb.p));
  // Tensors sharing rows share one mode; at least one tensor.
  CHECK_THROWS_AS(HostAdam({config(1, DeferredMode::exact), config(4, DeferredMode::approx)}, 4), Error);
  CHECK_THROWS_AS(HostAdam(std::vector<HostAdamConfig>{}, 4), Error);
}

TEST_CASE("host Adam rejects bad ids and steps, and follows densification", "[train][optim]") {
  const uint32_t width = 2;
  State s(5, width, 1);
  HostAdam a(config(width, DeferredMode::exact), 5);
  const float g[6] = {1, 2, 3, 4, 5, 6};
  const uint32_t dup[3] = {1, 3, 1}, out[1] = {5}, one[1] = {1};
  CHECK_THROWS_AS(a.step(s.p.data(), s.m.data(), s.v.data(), dup, g, 3, 1, 1e-2f), Error);
  CHECK_THROWS_AS(a.step(s.p.data(), s.m.data(), s.v.data(), out, g, 1, 1, 1e-2f), Error);
  CHECK(a.counters()[1] == 0);  // a rejected call leaves no marks
  CHECK(a.counters()[3] == 0);
  CHECK_THROWS_AS(a.step(s.p.data(), s.m.data(), s.v.data(), one, g, 1, 0, 1e-2f), Error);
  a.step(s.p.data(), s.m.data(), s.v.data(), one, g, 1, 1, 1e-2f);
  a.step(s.p.data(), s.m.data(), s.v.data(), one, g, 1, 2, 1e-2f);
  CHECK_THROWS_AS(a.step(s.p.data(), s.m.data(), s.v.data(), one, g, 1, 4, 1e-2f), Error);  // gap, pending
  CHECK(a.counters()[0] == 2);
  // Reorder/clone/drop: new row 0 = old 1, new 1 = old 0, new 2 = fresh, new 3 = old 0 (clone).
  const uint32_t src[4] = {1, 0, UINT32_MAX, 0};
  a.permute(src, 4);
  REQUIRE(a.rows() == 4);
  CHECK(a.counters()[0] == 0);
  CHECK(a.counters()[1] == 2);
  CHECK(a.counters()[2] == 0);
  CHECK(a.counters()[3] == 2);
  a.resize(6);
  CHECK(a.counters()[5] == 0);
  std::vector<float> p(6 * width, 1.f), m(6 * width, 0.f), v(6 * width, 0.f);
  a.flush(p.data(), m.data(), v.data());
  CHECK_FALSE(a.pending());
  a.step(p.data(), m.data(), v.data(), one, g, 1, 100, 1e-2f);  // after a flush the step may jump
  CHECK(a.last_step() == 100);
  HostAdamConfig bad = config(0, DeferredMode::exact);
  CHECK_THROWS_AS(HostAdam(bad, 1), Error);
  bad = config(2, DeferredMode::exact);
  bad.eps = 0.f;
  CHECK_THROWS_AS(HostAdam(bad, 1), Error);
}

TEST_CASE("fp16 and bf16 moment storage: exact round trips, round to nearest even, saturation", "[train][optim]") {
  using namespace half_bits;
  // Every finite half and every non-NaN bf16 survives float and back unchanged.
  size_t fp16_bad = 0, bf16_bad = 0;
  for (uint32_t h = 0; h < 0x10000u; ++h) {
    const uint16_t b = uint16_t(h);
    if ((b & 0x7c00u) != 0x7c00u && fp16_from_float(float_from_fp16(b)) != b) ++fp16_bad;
    if ((b & 0x7f80u) != 0x7f80u && bf16_from_float(float_from_bf16(b)) != b) ++bf16_bad;
  }
  CHECK(fp16_bad == 0);
  CHECK(bf16_bad == 0);
  // Ties go to the even neighbour, in the normal and the subnormal range.
  CHECK(fp16_from_float(1.f + 0x1p-11f) == 0x3c00u);             // 1 + half an ulp -> 1
  CHECK(fp16_from_float(1.f + 3 * 0x1p-11f) == 0x3c02u);         // 1 + 1.5 ulp -> 1 + 2 ulp
  CHECK(fp16_from_float(1.f + 0x1p-11f + 0x1p-20f) == 0x3c01u);  // just above the tie -> up
  CHECK(fp16_from_float(0x1p-25f) == 0x0000u);                   // half the smallest subnormal -> 0
  CHECK(fp16_from_float(3 * 0x1p-25f) == 0x0002u);               // 1.5 subnormal ulps -> 2
  CHECK(fp16_from_float(-0x1p-14f) == 0x8400u);                  // smallest normal, sign kept
  CHECK(bf16_from_float(1.f + 0x1p-8f) == 0x3f80u);
  CHECK(bf16_from_float(1.f + 3 * 0x1p-8f) == 0x3f82u);
  // Beyond the largest finite fp16 the value saturates (moments stay finite); NaN stays NaN.
  CHECK(fp16_from_float(65519.f) == 0x7bffu);
  CHECK(fp16_from_float(1e30f) == 0x7bffu);
  CHECK(fp16_from_float(-INFINITY) == 0xfbffu);
  CHECK(std::isnan(float_from_fp16(fp16_from_float(NAN))));
  CHECK(std::isnan(float_from_bf16(bf16_from_float(NAN))));
#ifdef __FLT16_MAX__
  // Against the compiler's IEEE conversion on random floats across the fp16 range.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> e(-26.f, 16.f);
  size_t differ = 0;
  for (int i = 0; i < 200000; ++i) {
    const float x = std::exp2(e(rng)) * (rng() & 1 ? 1.f : -1.f);
    if (std::abs(x) >= 65504.f) continue;
    const _Float16 h = _Float16(x);
    uint16_t hb;
    std::memcpy(&hb, &h, 2);
    differ += hb != fp16_from_float(x);
  }
  CHECK(differ == 0);
#endif

  // The moment encoding: m and sqrt(v) in fp16 scaled by 2^22, m and v in bf16. Relative error of one
  // store over the range of gradients training produces (|g| 1e-10 .. 1e-2; fp16's scaled normal range
  // starts at 1.5e-11, below it the relative error grows as the subnormals thin out).
  const HostPrecision prec = GENERATE(HostPrecision::fp16, HostPrecision::bf16);
  std::mt19937 rng2(9);
  std::uniform_real_distribution<float> lg(-10.f, -2.f);
  const size_t n = 100000;
  std::vector<float> m(n), v(n), m_back(n), v_back(n);
  std::vector<uint16_t> m16(n), v16(n);
  for (size_t i = 0; i < n; ++i) {
    m[i] = std::pow(10.f, lg(rng2)) * (i & 1 ? -1.f : 1.f);
    const float g = std::pow(10.f, lg(rng2));
    v[i] = g * g;
  }
  encode_moments(m.data(), m16.data(), n, prec, MomentKind::first);
  encode_moments(v.data(), v16.data(), n, prec, MomentKind::second);
  decode_moments(m16.data(), m_back.data(), n, prec, MomentKind::first);
  decode_moments(v16.data(), v_back.data(), n, prec, MomentKind::second);
  double max_rel_m = 0, max_rel_v = 0;
  for (size_t i = 0; i < n; ++i) {
    max_rel_m = std::max(max_rel_m, std::abs(double(m_back[i]) - m[i]) / std::abs(double(m[i])));
    max_rel_v = std::max(max_rel_v, std::abs(double(v_back[i]) - v[i]) / double(v[i]));
  }
  // Storing sqrt(v) is stable: decoding and encoding again gives the same bits.
  std::vector<uint16_t> v16_again(n);
  encode_moments(v_back.data(), v16_again.data(), n, prec, MomentKind::second);
  CHECK(v16_again == v16);
  std::printf("[hadam] %s moments, |g| 1e-10..1e-2: max rel error m %.3g, v %.3g\n", host_precision_name(prec),
              max_rel_m, max_rel_v);
  if (prec == HostPrecision::fp16) {
    CHECK(max_rel_m <= 0x1p-11 * 1.0001);
    CHECK(max_rel_v <= 0x1p-10 * 1.0001);  // v = s^2 doubles the relative error of s
  } else {
    CHECK(max_rel_m <= 0x1p-8 * 1.0001);
    CHECK(max_rel_v <= 0x1p-8 * 1.0001);
  }
  // Plain fp16 (no scale, v itself) flushes most of these v to zero.
  size_t plain_v_zero = 0;
  for (size_t i = 0; i < n; ++i) plain_v_zero += fp16_from_float(v[i]) == 0;
  CHECK(plain_v_zero > n * 3 / 4);  // every v below 3e-8, i.e. |g| below 1.7e-4: 78% of these
}

TEST_CASE("16-bit moments drift against fp32 is bounded over a long sparse sequence", "[train][optim]") {
  const HostPrecision prec = GENERATE(HostPrecision::fp16, HostPrecision::bf16);
  const DeferredMode mode = GENERATE(DeferredMode::exact, DeferredMode::dense);
  const size_t rows = 210;
  const uint32_t width = 13;
  const int steps = 10000;
  State ref32(rows, width, 7);
  State s16(rows, width, 7);
  std::vector<uint16_t> m16(rows * width, 0), v16(rows * width, 0);
  HostAdamConfig c16 = config(width, mode);
  c16.moments = prec;
  HostAdam a32(config(width, mode), rows), a16(c16, rows);
  TouchPlan plan(rows, width, 11);
  std::vector<uint32_t> ids;
  std::vector<float> grads;
  for (int t = 1; t <= steps; ++t) {
    plan.make(t, ids, grads);
    for (float& g : grads) g *= 1e-5f;  // 3DGS-sized gradients: 1e-9 .. 1e-5 per row scale
    const float lr = lr_of(t, true);
    a32.step(ref32.p.data(), ref32.m.data(), ref32.v.data(), ids.data(), grads.data(), ids.size(), t, lr);
    a16.step(s16.p.data(), m16.data(), v16.data(), ids.data(), grads.data(), ids.size(), t, lr);
  }
  a32.flush(ref32.p.data(), ref32.m.data(), ref32.v.data());
  a16.flush(s16.p.data(), m16.data(), v16.data());
  const State p0(rows, width, 7);
  double max_abs = 0, max_travel = 0;
  for (size_t i = 0; i < s16.p.size(); ++i) {
    max_abs = std::max(max_abs, std::abs(double(s16.p[i]) - double(ref32.p[i])));
    max_travel = std::max(max_travel, std::abs(double(ref32.p[i]) - double(p0.p[i])));
  }
  std::vector<float> m_back(rows * width), v_back(rows * width);
  decode_moments(m16.data(), m_back.data(), m16.size(), prec, MomentKind::first);
  decode_moments(v16.data(), v_back.data(), v16.size(), prec, MomentKind::second);
  CHECK(all_finite(s16.p));
  CHECK(all_finite(m_back));
  CHECK(all_finite(v_back));
  std::printf("[hadam] %s moments vs fp32 (%s), 10k sparse steps: max |dp| = %.3g (max travel %.3g, %.2f%%)\n",
              host_precision_name(prec), mode == DeferredMode::dense ? "dense" : "exact", max_abs, max_travel,
              100.0 * max_abs / max_travel);
  // Adam's step m / sqrt(v) sees the relative rounding of the stored moments (2^-11 fp16, 2^-8 bf16),
  // once per update of a row: once per touch (and per 16 skipped steps) in exact mode, every step in
  // dense mode. Per-step rounding also stalls the decay of v: v * 0.999 moves v by 1e-3 relative, less
  // than half a bf16 ulp (2^-9 .. 2^-8), so in dense bf16 an untouched row's v does not decay at all and
  // its later steps come out too small (fp16 stores sqrt(v), which moves by 5e-4: about half an ulp).
  // Measured max |dp| / max travel (10k steps, lr decaying 1e-2 -> 1e-4): exact fp16 1.2%, bf16 4.3%;
  // dense fp16 7.4%, bf16 16%. The bounds are twice that.
  const double bound = mode == DeferredMode::exact ? (prec == HostPrecision::fp16 ? 0.024 : 0.087)
                                                   : (prec == HostPrecision::fp16 ? 0.15 : 0.32);
  CHECK(max_abs < bound * max_travel);
}

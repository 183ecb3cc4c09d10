// The two row kernels of HostAdam (deferred_adam.cpp), written once against a small vector type `V`
// (lanes, zero, set1, load, store, add, sub, mul, div, sqrt) and included once per instruction set:
// scalar, SSE2 and AVX2 (the AVX2 copy inside `#pragma GCC target("avx2")`, which is why this is an
// include and not a template: a template's body would not pick up the target of its instantiation).
// The columns a vector does not cover are done one float at a time with the same operations, so every
// element sees the same correctly-rounded +, -, *, /, sqrt sequence on every path: the same bits.
//
// Included inside a namespace that defines `V`, `Scal` (the scalar type used for the tail) and
// `RowConsts` / `MoveConsts` from deferred_adam.cpp.

// n Adam moves on one row, in place. Move s (0-based) uses the constants mc[s]; the last move uses the
// gradient g (nullptr: zero), the others are zero-gradient moves (the replay of skipped steps). With
// n = 1 this is the dense step. The moves are the outer loop: one move is a chain of ~50 cycles of
// dependent sqrt/div latency per element, so sweeping the whole row per move gives the core the row's
// independent vectors to overlap; the row (3 * width floats) stays in L1 between moves, so a replay still
// reads and writes it from memory once.
static void exact_row(float* __restrict p, float* __restrict m, float* __restrict v, const float* __restrict g,
                      uint32_t width, const RowConsts& rc, const MoveConsts* mc, int n) {
  const typename V::T b1 = V::set1(rc.b1), omb1 = V::set1(rc.one_minus_b1);
  const typename V::T b2 = V::set1(rc.b2), omb2 = V::set1(rc.one_minus_b2), eps = V::set1(rc.eps);
  for (int s = 0; s < n; ++s) {
    const float* gs = (s == n - 1) ? g : nullptr;
    const typename V::T bc2 = V::set1(mc[s].bc2_sqrt);
    const float* ss = mc[s].step_size;
    uint32_t k = 0;
    for (; k + V::lanes <= width; k += V::lanes) {
      const typename V::T gk = gs ? V::load(gs + k) : V::zero();
      const typename V::T mk = V::add(V::mul(b1, V::load(m + k)), V::mul(omb1, gk));
      const typename V::T vk = V::add(V::mul(b2, V::load(v + k)), V::mul(omb2, V::mul(gk, gk)));
      const typename V::T denom = V::add(V::div(V::sqrt(vk), bc2), eps);
      V::store(p + k, V::sub(V::load(p + k), V::mul(V::load(ss + k), V::div(mk, denom))));
      V::store(m + k, mk);
      V::store(v + k, vk);
    }
    for (; k < width; ++k) {
      const float gk = gs ? gs[k] : 0.f;
      const float mk = rc.b1 * m[k] + rc.one_minus_b1 * gk;
      const float vk = rc.b2 * v[k] + rc.one_minus_b2 * (gk * gk);
      const float denom = Scal::sqrt(vk) / mc[s].bc2_sqrt + rc.eps;
      p[k] = p[k] - ss[k] * (mk / denom);
      m[k] = mk;
      v[k] = vk;
    }
  }
}

// The paper's closed-form catch-up (Eq. 2-3, Fig. 10 lines 34-42), in place. w_scale (per column, or
// nullptr when nothing was skipped) moves the weight by w_scale * m / (sqrt(v) + eps) with the stale
// m, v; then, when cur is given, m and v are scaled by m_scale, v_scale (= b1^(k+1), b2^(k+1)) together
// with the current gradient's contribution and the current move is applied; without cur (flush) m and v
// are only scaled (m_scale, v_scale = b1^k, b2^k).
static void approx_row(float* __restrict p, float* __restrict m, float* __restrict v, const float* __restrict g,
                       uint32_t width, const RowConsts& rc, const float* w_scale, float m_scale, float v_scale,
                       const MoveConsts* cur) {
  uint32_t k = 0;
  {
    const typename V::T omb1 = V::set1(rc.one_minus_b1), omb2 = V::set1(rc.one_minus_b2), eps = V::set1(rc.eps);
    const typename V::T ms = V::set1(m_scale), vs = V::set1(v_scale);
    for (; k + V::lanes <= width; k += V::lanes) {
      typename V::T pk = V::load(p + k), mk = V::load(m + k), vk = V::load(v + k);
      if (w_scale) pk = V::sub(pk, V::mul(V::load(w_scale + k), V::div(mk, V::add(V::sqrt(vk), eps))));
      if (cur) {
        const typename V::T gk = g ? V::load(g + k) : V::zero();
        mk = V::add(V::mul(ms, mk), V::mul(omb1, gk));
        vk = V::add(V::mul(vs, vk), V::mul(omb2, V::mul(gk, gk)));
        const typename V::T denom = V::add(V::div(V::sqrt(vk), V::set1(cur->bc2_sqrt)), eps);
        pk = V::sub(pk, V::mul(V::load(cur->step_size + k), V::div(mk, denom)));
      } else {
        mk = V::mul(ms, mk);
        vk = V::mul(vs, vk);
      }
      V::store(p + k, pk);
      V::store(m + k, mk);
      V::store(v + k, vk);
    }
  }
  for (; k < width; ++k) {
    float pk = p[k], mk = m[k], vk = v[k];
    if (w_scale) pk = pk - w_scale[k] * (mk / (Scal::sqrt(vk) + rc.eps));
    if (cur) {
      const float gk = g ? g[k] : 0.f;
      mk = m_scale * mk + rc.one_minus_b1 * gk;
      vk = v_scale * vk + rc.one_minus_b2 * (gk * gk);
      const float denom = Scal::sqrt(vk) / cur->bc2_sqrt + rc.eps;
      pk = pk - cur->step_size[k] * (mk / denom);
    } else {
      mk = m_scale * mk;
      vk = v_scale * vk;
    }
    p[k] = pk;
    m[k] = mk;
    v[k] = vk;
  }
}

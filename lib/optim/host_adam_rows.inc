// The two row kernels of HostAdam (host_adam_kernels.h), written once against a small vector type `V`
// (lanes, zero, set1, load, store, add, sub, mul, div, sqrt) and included once per instruction set:
// scalar, SSE2, AVX2 and AVX-512F (the wide copies inside `#pragma GCC target(...)`, which is why this is
// an include and not a template: a template's body would not pick up the target of its instantiation).
// The floats a vector does not cover are done one at a time with the same operations, so every element
// sees the same correctly-rounded +, -, *, /, sqrt sequence on every path: the same bits.
//
// Included inside a namespace that defines `V` and `Scal` (the scalar type used for the tail); a "row"
// here is any run of contiguous floats, e.g. several gathered rows of a narrow tensor.

// The n moves of exact_row on N vectors starting at float k, held in registers from the first move to the
// last: the row is loaded and stored once however many moves are replayed, and the N vectors' sqrt and
// divides are independent, so the core overlaps them (move s + 1 of a vector only waits for the
// multiply-add that advances its m and v, not for move s's divides).
template <int N>
static inline void exact_vectors(float* __restrict p, float* __restrict m, float* __restrict v,
                                 const float* __restrict g, uint32_t k, const RowConsts& rc, const MoveConsts* mc,
                                 int n) {
  using T = typename V::T;
  const T b1 = V::set1(rc.b1), omb1 = V::set1(rc.one_minus_b1);
  const T b2 = V::set1(rc.b2), omb2 = V::set1(rc.one_minus_b2);
  T pk[N], mk[N], vk[N];
  for (int i = 0; i < N; ++i) {
    pk[i] = V::load(p + k + i * V::lanes);
    mk[i] = V::load(m + k + i * V::lanes);
    vk[i] = V::load(v + k + i * V::lanes);
  }
  for (int s = 0; s < n; ++s) {
    const float* gs = (s == n - 1) ? g : nullptr;
    const T eps = V::set1(mc[s].eps_hat);
    const float* ss = mc[s].step_size + k;
    for (int i = 0; i < N; ++i) {
      const T gk = gs ? V::load(gs + k + i * V::lanes) : V::zero();
      mk[i] = V::add(V::mul(b1, mk[i]), V::mul(omb1, gk));
      vk[i] = V::add(V::mul(b2, vk[i]), V::mul(omb2, V::mul(gk, gk)));
      const T denom = V::add(V::sqrt(vk[i]), eps);
      pk[i] = V::sub(pk[i], V::mul(V::load(ss + i * V::lanes), V::div(mk[i], denom)));
    }
  }
  for (int i = 0; i < N; ++i) {
    V::store(p + k + i * V::lanes, pk[i]);
    V::store(m + k + i * V::lanes, mk[i]);
    V::store(v + k + i * V::lanes, vk[i]);
  }
}

// n Adam moves on one row, in place. Move s (0-based) uses the constants mc[s]; the last move uses the
// gradient g (nullptr: zero), the others are zero-gradient moves (the replay of skipped steps). With
// n = 1 this is the dense step. Each float goes through its n moves in order; rows are done in blocks of
// up to 4 vectors (exact_vectors; an SH row of 48 floats is one block of 3 AVX-512 vectors), the floats
// past the last vector one at a time.
static void exact_row(float* __restrict p, float* __restrict m, float* __restrict v, const float* __restrict g,
                      uint32_t width, const RowConsts& rc, const MoveConsts* mc, int n) {
  uint32_t k = 0;
  for (; k + 4 * V::lanes <= width; k += 4 * V::lanes) exact_vectors<4>(p, m, v, g, k, rc, mc, n);
  const uint32_t left = (width - k) / V::lanes;  // 0 .. 3 whole vectors, done together
  if (left == 3) exact_vectors<3>(p, m, v, g, k, rc, mc, n);
  if (left == 2) exact_vectors<2>(p, m, v, g, k, rc, mc, n);
  if (left == 1) exact_vectors<1>(p, m, v, g, k, rc, mc, n);
  k += left * V::lanes;
  for (; k < width; ++k) {
    float pk = p[k], mk = m[k], vk = v[k];
    for (int s = 0; s < n; ++s) {
      const float gk = (s == n - 1 && g) ? g[k] : 0.f;
      mk = rc.b1 * mk + rc.one_minus_b1 * gk;
      vk = rc.b2 * vk + rc.one_minus_b2 * (gk * gk);
      const float denom = Scal::sqrt(vk) + mc[s].eps_hat;
      pk = pk - mc[s].step_size[k] * (mk / denom);
    }
    p[k] = pk;
    m[k] = mk;
    v[k] = vk;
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
        const typename V::T denom = V::add(V::sqrt(vk), V::set1(cur->eps_hat));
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
      const float denom = Scal::sqrt(vk) + cur->eps_hat;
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

// The 16-bit moment storage of host_precision.h, compiled here so that its loops vectorize at this
// instruction set's width; the square roots of fp16's second moments go through V::sqrt (std::sqrt's
// errno keeps a loop around it scalar). The same operations as decode_moments / encode_moments.
static void decode_row(const uint16_t* src, float* dst, uint32_t n, HostPrecision p, MomentKind kind) {
  decode_moments(src, dst, n, p, kind);
}

static void encode_row(const float* src, uint16_t* dst, uint32_t n, HostPrecision p, MomentKind kind) {
  if (p != HostPrecision::fp16 || kind != MomentKind::second) {
    encode_moments(src, dst, n, p, kind);
    return;
  }
  constexpr uint32_t block = 64;
  float roots[block];
  for (uint32_t i = 0; i < n; i += block) {
    const uint32_t b = n - i < block ? n - i : block;
    uint32_t k = 0;
    for (; k + V::lanes <= b; k += V::lanes) V::store(roots + k, V::sqrt(V::load(src + i + k)));
    for (; k < b; ++k) roots[k] = Scal::sqrt(src[i + k]);
    encode_moments(roots, dst + i, b, p, MomentKind::first);  // fp16_from_float(sqrt(v) * 2^22)
  }
}

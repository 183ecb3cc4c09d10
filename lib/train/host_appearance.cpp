#include "train/host_appearance.h"

#include <chrono>
#include <cstring>
#include <string>

#include "gsscale/errors.h"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace gss {

namespace {

// The host Adam visits a few percent of the rows per step, scattered: with 4 KB pages nearly every row
// of every array is a TLB miss (a page walk), which bounds it more than the bytes do. Asks the kernel for
// transparent huge pages over the 2 MB blocks inside the array (before the first touch below); where it
// cannot or will not, nothing changes. Measured at 1M rows, one thread: exact 15-22 -> 11-15 ms a step.
void advise_huge_pages(void* ptr, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t huge = uintptr_t(2) << 20;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(ptr) + huge - 1) & ~(huge - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(ptr) + bytes) & ~(huge - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // advice: failure is fine
#else
  (void)ptr;
  (void)bytes;
#endif
}

}  // namespace

HostArray::HostArray(Context& ctx, const char* owner, size_t count, HostPrecision storage, MomentKind kind)
    : buffer_(ctx, owner, count * host_precision_bytes(storage), Residency::mapped_host),
      count_(count),
      storage_(storage),
      kind_(kind) {
  if (count == 0) return;
  ptr_ = buffer_.map();
  advise_huge_pages(ptr_, count * host_precision_bytes(storage));
  std::memset(ptr_, 0, count * host_precision_bytes(storage));  // all-zero bits are 0 in every storage
}

void HostArray::throw_not_float() const {
  throw Error(std::string("HostArray '") + buffer_.owner() + "': a " + host_precision_name(storage_) +
              " array has no float view");
}

void HostArray::read_from(const Buffer& src) {
  if (count_ == 0) return;
  if (storage_ == HostPrecision::fp32) {
    src.read(ptr_, count_ * sizeof(float));
    return;
  }
  std::vector<float> tmp(count_);
  src.read(tmp.data(), count_ * sizeof(float));
  encode_moments(tmp.data(), static_cast<uint16_t*>(ptr_), count_, storage_, kind_);
}

void HostArray::write_to(Buffer& dst) const {
  if (count_ == 0) return;
  if (storage_ == HostPrecision::fp32) {
    dst.write(ptr_, count_ * sizeof(float));
    return;
  }
  std::vector<float> tmp(count_);
  decode_moments(static_cast<const uint16_t*>(ptr_), tmp.data(), count_, storage_, kind_);
  dst.write(tmp.data(), count_ * sizeof(float));
}

std::vector<float> HostArray::to_floats() const {
  std::vector<float> out(count_);
  if (count_ == 0) return out;
  if (storage_ == HostPrecision::fp32) std::memcpy(out.data(), ptr_, count_ * sizeof(float));
  else decode_moments(static_cast<const uint16_t*>(ptr_), out.data(), count_, storage_, kind_);
  return out;
}

void HostArray::from_floats(const float* values) {
  if (count_ == 0) return;
  if (storage_ == HostPrecision::fp32) std::memcpy(ptr_, values, count_ * sizeof(float));
  else encode_moments(values, static_cast<uint16_t*>(ptr_), count_, storage_, kind_);
}

HostArray::~HostArray() {
  if (ptr_) {
    try {
      buffer_.unmap(ptr_);
    } catch (...) {
      // Destructors never throw; the buffer is released either way.
    }
  }
}

namespace {

HostAdamConfig sh_config(int K, DeferredMode mode, const AppearanceLrs& lrs, HostPrecision moments) {
  HostAdamConfig c;
  c.width = uint32_t(3 * K);
  c.mode = mode;
  c.moments = moments;
  // DC at the step's lr (sh0), the higher bands at shN: the device kernel's two-rate SH tensor.
  c.column_lr_scale.assign(c.width, double(lrs.shN) / double(lrs.sh0));
  for (int k = 0; k < 3; ++k) c.column_lr_scale[k] = 1.0;
  return c;
}

HostAdamConfig opacity_config(DeferredMode mode, HostPrecision moments) {
  HostAdamConfig c;
  c.width = 1;
  c.mode = mode;
  c.moments = moments;
  return c;
}

}  // namespace

HostAppearance::HostAppearance(Context& ctx, size_t n, int K_, DeferredMode mode, const AppearanceLrs& lrs_,
                               HostPrecision moments)
    : rows(n),
      K(K_),
      lrs(lrs_),
      opacity(ctx, "host appearance", n),
      opacity_m(ctx, "host adam", n, moments, MomentKind::first),
      opacity_v(ctx, "host adam", n, moments, MomentKind::second),
      sh(ctx, "host appearance", n * 3 * K_),
      sh_m(ctx, "host adam", n * 3 * K_, moments, MomentKind::first),
      sh_v(ctx, "host adam", n * 3 * K_, moments, MomentKind::second),
      adam({opacity_config(mode, moments), sh_config(K_, mode, lrs_, moments)}, n) {}

void HostAppearance::apply_pending() {
  if (pending.step == 0) return;
  const size_t m = pending.ids.size();
  const bool dense = adam.mode() == DeferredMode::dense;
  uint64_t forced = 0, ahead = 0, moves = dense ? rows : m;
  if (traffic && !dense && adam.last_step() > 0) {
    // Rows at 15 skips that this step does not touch are forced (15 replayed moves + the current one); a
    // touched row replays its skips, unless forwarding moved it already (ahead: no move, no bytes here).
    const uint8_t* c = adam.counters();
    for (size_t i = 0; i < rows; ++i) forced += c[i] == HostAdam::max_skips;
    for (size_t j = 0; j < m; ++j) {
      const uint8_t k = c[pending.ids[j]];
      forced -= k == HostAdam::max_skips;
      if (k & HostAdam::ahead) {
        ++ahead;
        --moves;  // its one move (counted above) happened in forward_rows
      } else {
        moves += k & 0x0F;
      }
    }
    moves += forced * (HostAdam::max_skips + 1);
  }
  HostAdam::TensorArgs t[2];
  t[opacity_tensor] = {opacity.data(), opacity_m.raw(), opacity_v.raw(), pending.v_opacity.data(), lrs.opacity};
  t[sh_tensor] = {sh.data(), sh_m.raw(), sh_v.raw(), pending.v_sh.data(), lrs.sh0};
  const auto t0 = std::chrono::steady_clock::now();
  adam.step(t, pending.ids.data(), m, pending.step);
  if (traffic) {
    const auto t1 = std::chrono::steady_clock::now();
    traffic->seconds += std::chrono::duration<double>(t1 - t0).count();
    traffic->last_start = t0;
    traffic->last_end = t1;
    const uint64_t moved = dense ? rows : m - ahead + forced;
    const uint64_t element_bytes = 4 + 2 * host_precision_bytes(adam.moment_storage());
    for (const uint64_t w : {uint64_t(1), uint64_t(3) * uint64_t(K)})
      traffic->bytes += moved * w * element_bytes * 2 + (m - ahead) * w * 4;
    traffic->bytes += m * 4 + uint64_t(rows) * 2;
    traffic->touched_rows += m;
    traffic->forced_rows += forced;
    traffic->ahead_rows += ahead;
    traffic->moved_rows += moved;
    traffic->row_moves += moves;
    ++traffic->calls;
  }
  pending.step = 0;
}

void HostAppearance::sync() {
  apply_pending();
  HostAdam::TensorArgs t[2];
  t[opacity_tensor] = {opacity.data(), opacity_m.raw(), opacity_v.raw()};
  t[sh_tensor] = {sh.data(), sh_m.raw(), sh_v.raw()};
  adam.flush(t);
}

void HostAppearance::forward_rows(const std::vector<uint32_t>& ids, float* opacity_out, float* sh_out) {
  const size_t w = size_t(3) * K;
  auto gather = [&] {
    for (size_t i = 0; i < ids.size(); ++i) {
      opacity_out[i] = opacity.data()[ids[i]];
      std::memcpy(sh_out + i * w, sh.data() + size_t(ids[i]) * w, w * sizeof(float));
    }
  };
  if (pending.step == 0) {
    gather();
    return;
  }
  // Where each requested row's gradient sits in the pending step (both id lists are ascending).
  std::vector<int64_t> grad_index(ids.size(), -1);
  for (size_t i = 0, j = 0; i < ids.size(); ++i) {
    while (j < pending.ids.size() && pending.ids[j] < ids[i]) ++j;
    if (j < pending.ids.size() && pending.ids[j] == ids[i]) grad_index[i] = int64_t(j);
  }
  if (adam.mode() == DeferredMode::exact) {
    // In place: these rows' replay (and pending move) is done once, here, and the pending step's host Adam
    // leaves them alone. The same bits. The thread that moves a row copies it out while it is in cache.
    HostAdam::TensorArgs t[2];
    t[opacity_tensor] = {opacity.data(),           opacity_m.raw(), opacity_v.raw(),
                         pending.v_opacity.data(), lrs.opacity,     opacity_out};
    t[sh_tensor] = {sh.data(), sh_m.raw(), sh_v.raw(), pending.v_sh.data(), lrs.sh0, sh_out};
    adam.forward_rows_in_place(t, ids.data(), ids.size(), grad_index.data(), pending.step);
    return;
  }
  // forward_rows only reads the arrays.
  auto args = [](const HostArray& p, const HostArray& m, const HostArray& v, const std::vector<float>& g, float lr,
                 float* out) {
    return HostAdam::TensorArgs{
        const_cast<float*>(p.data()), const_cast<void*>(m.raw()), const_cast<void*>(v.raw()), g.data(), lr, out};
  };
  HostAdam::TensorArgs t[2];
  t[opacity_tensor] = args(opacity, opacity_m, opacity_v, pending.v_opacity, lrs.opacity, opacity_out);
  t[sh_tensor] = args(sh, sh_m, sh_v, pending.v_sh, lrs.sh0, sh_out);
  adam.forward_rows(t, ids.data(), ids.size(), grad_index.data(), pending.step);
}

}  // namespace gss

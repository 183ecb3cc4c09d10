// Densification of the host appearance (gsscale mode): the host copy of densify_scatter's rules for the
// opacity logits, SH coefficients and their Adam moments, so a refine never brings them to the device.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "gsscale/errors.h"
#include "train/host_appearance.h"

namespace gss {
namespace {

// cl/densify.cl's code bits.
constexpr uint32_t kSplit = 8u, kRows = 7u;
constexpr uint32_t kNewRow = 0xffffffffu;  // HostAdam::permute: a new row

size_t element_bytes(const HostArray& a) { return a.storage() == HostPrecision::fp32 ? 4 : 2; }

// dst row r = src row g (w elements), or zeros when g is kNewRow.
void move_rows(const HostArray& src, HostArray& dst, const std::vector<uint32_t>& from, size_t w) {
  const size_t row_bytes = w * element_bytes(src);
  const auto* s = static_cast<const unsigned char*>(src.raw());
  auto* d = static_cast<unsigned char*>(dst.raw());
  const long long m = static_cast<long long>(from.size());
#pragma omp parallel for schedule(static)
  for (long long r = 0; r < m; ++r) {
    if (from[r] == kNewRow) std::memset(d + size_t(r) * row_bytes, 0, row_bytes);
    else std::memcpy(d + size_t(r) * row_bytes, s + size_t(from[r]) * row_bytes, row_bytes);
  }
}

}  // namespace

std::unique_ptr<HostAppearance> refined_appearance(Context& ctx, HostAppearance& a, const std::vector<uint32_t>& codes,
                                                   const std::vector<uint32_t>& offsets, uint32_t m) {
  const size_t n = a.rows;
  if (codes.size() != n || offsets.size() != n + 1 || offsets[n] != m)
    throw Error("refined_appearance: a plan for " + std::to_string(codes.size()) + " Gaussians and " +
                std::to_string(m) + " rows does not fit " + std::to_string(n) + " host rows");
  if (a.pending.step != 0 || a.adam.pending())
    throw Error("refined_appearance: the host appearance has pending updates (sync() first)");
  // For every output row: the old row it copies (parameters), and whether it is new (zero moments).
  std::vector<uint32_t> param_from(m), moment_from(m);
  for (size_t g = 0; g < n; ++g) {
    uint32_t row = offsets[g];
    for (uint32_t slot = 0; slot < 3; ++slot) {
      if (!(codes[g] & (1u << slot) & kRows)) continue;
      if (row >= m) throw Error("refined_appearance: the plan's offsets pass its row count");
      const bool is_new = (codes[g] & kSplit) || slot == 2;
      param_from[row] = uint32_t(g);
      moment_from[row] = is_new ? kNewRow : uint32_t(g);
      ++row;
    }
  }
  auto out = std::make_unique<HostAppearance>(ctx, m, a.K, a.adam.mode(), a.lrs, a.adam.moment_storage());
  out->traffic = a.traffic;
  const size_t w = size_t(3) * a.K;
  move_rows(a.opacity, out->opacity, param_from, 1);
  move_rows(a.sh, out->sh, param_from, w);
  move_rows(a.opacity_m, out->opacity_m, moment_from, 1);
  move_rows(a.opacity_v, out->opacity_v, moment_from, 1);
  move_rows(a.sh_m, out->sh_m, moment_from, w);
  move_rows(a.sh_v, out->sh_v, moment_from, w);
  // The Adam carries on from the same step (its counters are all 0 after the sync).
  out->adam = a.adam;
  out->adam.permute(moment_from.data(), m);
  return out;
}

void reset_opacity(HostAppearance& a, float max_logit) {
  float* o = a.opacity.data();
  for (size_t i = 0; i < a.rows; ++i) o[i] = std::fmin(o[i], max_logit);
  std::memset(a.opacity_m.raw(), 0, a.rows * element_bytes(a.opacity_m));
  std::memset(a.opacity_v.raw(), 0, a.rows * element_bytes(a.opacity_v));
}

}  // namespace gss

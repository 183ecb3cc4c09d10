// Culling proportional to the visible set (issue 14, docs/offload.md "Culling from a spatial index"): a
// device-resident index over the resident geometry. Cells are runs of kCullCellSize consecutive Gaussians
// of a Morton order (a permutation held by the index; the model's ids and order stay as they are), each with
// a box that holds its means and a bound of its scales. A view tests the cells against conservative bounds of the
// projection's visibility rule, runs that exact rule (project_visible's) only on the Gaussians of the cells
// it keeps, and compacts a visibility bitmap into the ascending id list: the same VisibleSet as cull_visible.
#pragma once
#include <cstdint>
#include <optional>
#include <vector>

#include "render/cull_cell.h"
#include "render/gather.h"

namespace gss {

inline constexpr uint32_t kCullCellSize = 32;
// Cells per group: a view tests the groups' bounds first and the cells of the groups it keeps.
inline constexpr uint32_t kCullGroupCells = 32;

class CullIndex {
 public:
  // Enabled unless GSS_CULL_INDEX is off (core/env.h; then cull() is cull_visible, the brute force).
  CullIndex();
  explicit CullIndex(bool enabled) : enabled_(enabled) {}

  bool enabled() const { return enabled_; }

  // Exactly cull_visible(ctx, geometry, cam, params, window). Builds the index first when there is none or
  // the geometry is another model (size or buffers changed, or model_changed() was called); a build the
  // device budget refuses falls back to cull_visible (tried again at the next cull).
  VisibleSet cull(Context& ctx, const GaussianBuffers& geometry, const Camera& cam, const ProjectParams& params = {},
                  const PixelRect& window = {});

  // The geometry's values changed in place (an optimizer step): on the device (enqueued), one pass in id
  // order marks the cells a Gaussian left (mean out of the box or log-scale past the limit), and only those
  // are refitted. Must be called after every in-place update.
  // `checked`: the optimizer ran that pass itself as it moved the rows (adam_geometry_slots with
  // moved_rows_check()), so only the marked cells are refitted.
  void geometry_moved(Context& ctx, const GaussianBuffers& geometry, bool checked = false);
  // The buffers of that pass for an optimizer that runs it as it moves the rows; none when the next
  // geometry_moved() has nothing to check (the index is off or not built) or rebuilds instead.
  std::optional<CellCheck> moved_rows_check(const GaussianBuffers& geometry);
  // The model was replaced (densification, resume, load): the next cull rebuilds.
  void model_changed() { built_ = false; }
  // Hands back a set (one this index's cull() returned, or any VisibleSet of this model) once every reader of
  // it is enqueued: the next cull of the same model size reuses its [N] slot map, resetting only that set's
  // slots (enqueued on the same in-order queue, so after those readers ran). The trainer's cull per step
  // then costs what the view sees, not a write of 4 B per Gaussian.
  void recycle(VisibleSet&& used) noexcept;

  // For tests: the index's permutation and, for one view, which cells cull_cells keeps ([cells] 0/1).
  std::vector<uint32_t> permutation() const { return perm_.download<uint32_t>(n_); }
  // [cells, 8]: each cell's (box low, log-scale limit, box high, always), as cl/cull.cl keeps them.
  std::vector<float> cell_bounds() const { return bounds_.download<float>(size_t(cells_) * 8); }
  std::vector<uint32_t> cell_flags(Context& ctx, const Camera& cam, const ProjectParams& params,
                                   const PixelRect& window = {});

  struct Stats {
    uint64_t builds = 0, refits = 0, culls = 0, recycled_slot_maps = 0;
    uint32_t cells = 0, candidate_cells = 0;  // of the last cull
    uint32_t groups = 0;
    uint64_t device_bytes = 0;                // the index's own buffers (ledger owner "cull index")
  };
  const Stats& stats() const { return stats_; }

  struct Sides;  // a view's conservative bounds (cull_index.cpp)

 private:
  const Buffer& test_cells(Context& ctx, const Sides& sides);
  void build(Context& ctx, const GaussianBuffers& geometry);
  void release();
  void refit_dirty(Context& ctx, const GaussianBuffers& geometry);
  bool same_model(const GaussianBuffers& geometry) const;
  bool refits_next(const GaussianBuffers& geometry) const;  // geometry_moved() refits (does not rebuild)

  bool enabled_ = true;
  bool built_ = false;
  uint32_t n_ = 0, cells_ = 0, groups_ = 0;
  cl_mem means_ = nullptr, quats_ = nullptr, log_scales_ = nullptr;  // the model the index was built for
  uint64_t refits_since_build_ = 0;
  float min_tolerance_ = 0;
  Buffer perm_;     // [N] uint: Gaussian ids in Morton order
  Buffer cell_of_;  // [N] uint: the cell of each Gaussian
  Buffer bounds_;   // [cells, 2] float4: (box low, log-scale limit), (box high, always): cl/cull.cl
  Buffer dirty_;    // [cells] uint: a Gaussian left the bounds: refit
  Buffer group_bounds_;  // [groups, 2] float4: the union of the bounds of kCullGroupCells consecutive cells
  Buffer group_dirty_;   // [groups] uint: a cell of the group was refitted: refit the group
  // The cull's scratch, kept from one view to the next (ledger owner "culling"), and the recycled slot map
  // with the ids whose slots it still holds.
  struct Scratch {
    Buffer group_flags, cell_flags, cell_offsets, cells, bits, word_counts, word_offsets;
  } scratch_;
  Buffer spare_slots_, spare_ids_;
  uint32_t spare_count_ = 0;
  Stats stats_;
};

}  // namespace gss

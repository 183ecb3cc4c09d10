// Balance-aware image splitting (GS-Scale §4.4; docs/offload.md): a view whose visible set is too large for
// the device is rendered in parts. Each part owns a tile-aligned region of the view; it is culled, rendered
// and back-propagated on its own (with a halo, so the SSIM loss sees the neighbouring pixels), and the
// parts' gradients are summed row by row. The result is the whole view's gradient up to the order of float
// additions; only one part's render state is on the device at a time.
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/gaussians.h"
#include "gsscale/image.h"
#include "render/cull_index.h"
#include "render/gather.h"
#include "render/renderer.h"
#include "render/window.h"
#include "train/loss.h"

namespace gss {

// The render window of a region: the region grown by one tile (>= kLossHalo pixels) on every side that
// does not lie on the view's border.
PixelRect with_halo(const PixelRect& region, const Camera& cam);

// Splits `region` across its longer side at the tile line where the Gaussians its two halves see (with
// their halos) are most even. One device pass over all Gaussians counts both halves at every tile line
// (each count is count_visible of that half's halo window). Returns false when the region is one tile
// across on that side.
bool split_balanced(Context& ctx, const GaussianBuffers& geometry, const Camera& cam, const ProjectParams& params,
                    const PixelRect& region, PixelRect& first, PixelRect& second);

// The gradients of one training view for the rows of its visible set, summed over the parts.
struct ViewGrads {
  LossResult loss;                                   // the view's loss (v_render is not kept)
  std::vector<float> render;                         // [H, W, 3] the whole view's render
  Buffer v_means, v_quats, v_log_scales, v_means2d;  // [M, 3], [M, 4], [M, 3], [M, 2] on the device
  Buffer radii;                                      // [M, 2] int, non-zero where the view sees the row
  std::vector<float> v_opacity, v_sh;                // [M], [M, 3K] on the host
  std::vector<PixelRect> regions;                    // the regions rendered (more than asked after a split)
};

// What a view is rendered from: the device geometry of every Gaussian, and the appearance of the visible
// rows (already gathered on the host, row j for Gaussian visible.host[j]).
struct ViewInputs {
  const SceneBuffers* geometry = nullptr;  // means, quats, log_scales of all N Gaussians (appearance unused)
  const VisibleSet* visible = nullptr;    // the whole view's visible set
  const std::vector<float>* opacity = nullptr;  // [M] opacity logits of the visible rows
  const std::vector<float>* sh = nullptr;       // [M, 3K]
  int sh_degree = 0;                      // of the stored coefficients (K = (degree + 1)^2)
  // Optional: the same rows already on the device (the unsplit step uploads them while staging); the
  // whole-view render takes them over.
  Buffer* device_opacity = nullptr;  // [M]
  Buffer* device_sh = nullptr;       // [M, 3K]
  // Optional: the parts of a split view are culled from this index (else by cull_visible): the same sets.
  CullIndex* cull = nullptr;
  // Optional: host storage the SH gradients are downloaded into (moved into ViewGrads::v_sh), so a
  // training loop that hands the last step's vector back reuses its capacity instead of a fresh
  // allocation, zero fill and page faults for some 10 MB every step.
  std::vector<float>* v_sh_storage = nullptr;
};

// The device scene a render of `set` (the view's visible set or a part's, whose rows in the view's set
// are `rows`; null when `set` is the view's set) needs: geometry gathered on the device, the appearance
// rows uploaded from the host arrays of `in`.
SceneBuffers visible_subset(Context& ctx, const ViewInputs& in, const VisibleSet& set,
                           const std::vector<uint32_t>* rows);

// Forward only (evaluation): the view's render [H, W, 3], whole, or in parts when the device budget
// refuses the whole view (the same windows and split rule as view_gradients).
std::vector<float> render_view(Context& ctx, const ViewInputs& in, const Camera& cam, const RenderSettings& settings);

// Renders `cam` in the given regions (one empty region: the whole view, which is the unsplit step, bit for
// bit), computes the loss against `target` and back-propagates. A part refused by the ledger's device
// budget is split in two and retried; OutOfDeviceMemory escapes only when a one-tile part does not fit.
// The timer (benchmarks) gets the unsplit step's stages gather, render, loss, backward, download, or one
// "part" per part.
ViewGrads view_gradients(Context& ctx, const ViewInputs& in, const Camera& cam, const RenderSettings& settings,
                         const Image& target, float ssim_lambda, std::vector<PixelRect> regions,
                         StageTimer* timer = nullptr);

}  // namespace gss

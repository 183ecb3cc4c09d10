// Scale-out (docs/scale-out.md): a scene split into cells that train independently (VastGaussian,
// CityGaussian), then merged. gss::partition_scene cuts the ground plane into cells from the capture's
// points and assigns each cell the training views that see it; gss::core_gaussians keeps a trained
// cell's Gaussians that are its own, and gss::append_gaussians concatenates the cells' parts.
//
// The ground plane is spanned by the points' two principal axes (u: largest variance, v: the next), through
// their mean. A balanced k-d split cuts it: a region of k cells is cut across its wider side (by the
// extent of its points) at the point-count quantile floor(k/2) / k, so each cell's core holds about
// points / cells points. The cores tile the plane (half-open [lo, hi) boxes, unbounded at the outer sides),
// so every point and every Gaussian mean lies in exactly one core. A cell's margin is its core, clipped
// to the points' bounding box, grown on each side by `margin` times its extent on that axis; the cell
// starts from the points in its core and margin.
//
// Visibility rule: a training view joins a cell when its camera centre lies in the cell's core, or when
// at least `visibility` of the points that project inside the view's image (in front of the camera, no
// occlusion test) lie in the cell's core + margin: the share of the image the cell covers, in SfM points,
// as VastGaussian's projected-area rule. A cell no view reaches this way gets the view that covers the
// largest share of it. Every view lands in at least one cell (its camera centre's core). Deterministic:
// the same points, cameras and options give the same partition, bit for bit.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/dataset.h"
#include "gsscale/export.h"
#include "gsscale/gaussians.h"

namespace gss {

struct PartitionOptions {
  int cells = 2;             // >= 1, at most the number of points
  float margin = 0.2f;       // >= 0: each side of a core grows by this fraction of its extent
  // In (0, 1]: the share of a view's projected points that makes it the cell's. 0.5 was measured better
  // than 0.25 on city-aerial (docs/scale-out.md): a view that sees mostly other cells costs this cell's
  // steps and makes its Gaussians fake what lies outside it.
  float visibility = 0.5f;
};

// (u, v) on the ground plane.
using PlanePoint = std::array<double, 2>;

struct PartitionCell {
  PlanePoint core_lo{}, core_hi{};  // the core, [lo, hi) on u and v; -inf / +inf at the scene's outer sides
  PlanePoint margin_lo{}, margin_hi{};  // the core clipped to the points' bounds and grown by the margin, closed
  std::vector<uint32_t> core_points;  // indices of the points in the core, ascending
  std::vector<uint32_t> points;       // indices of the points in the core or the margin, ascending
  std::vector<size_t> views;          // the cell's training views (indices into the cameras), ascending
};

struct ScenePartition {
  std::array<double, 3> origin{};            // the points' mean
  std::array<double, 3> axis_u{}, axis_v{};  // the ground plane's axes (unit, orthogonal)
  float scene_scale = 1.f;                   // the whole capture's (every camera's), as one process trains it
  std::vector<PartitionCell> cells;

  PlanePoint plane(const std::array<float, 3>& p) const;
  bool in_core(size_t cell, const std::array<float, 3>& p) const;
  size_t core_of(const std::array<float, 3>& p) const;  // the one cell whose core holds p
};

// `cameras`: every view of the capture (their extent gives scene_scale); `train_views`: the indices of the
// ones to assign (held-out views are never any cell's). Throws gss::InputError for options out of range,
// no points, no training views, more cells than points, points that cannot be cut into that many cells
// (too many at one position), or a cell that no training view sees at all.
GSS_API ScenePartition partition_scene(const std::vector<std::array<float, 3>>& points,
                                       const std::vector<Camera>& cameras, const std::vector<size_t>& train_views,
                                       const PartitionOptions& options = {});
// The same from a capture's points, cameras and split; cells' views are indices into the dataset's views.
GSS_API ScenePartition partition_scene(const Dataset& dataset, const PartitionOptions& options = {});

// The rows of `model` whose means lie in the core of `cell`, in their order.
GSS_API GaussianSet core_gaussians(const ScenePartition& partition, size_t cell, const GaussianSet& model);
// Appends `part`'s rows to `model` (an empty model takes part's SH degree). Throws gss::Error when the
// SH degrees differ.
GSS_API void append_gaussians(GaussianSet& model, const GaussianSet& part);

}  // namespace gss

// The initial Gaussians in space-filling-curve order. A view sees a region of the scene; with the ids in
// Morton order of the means its Gaussians are runs of nearby ids instead of ids scattered over the whole
// model, so every pass over the visible subset (the cull index's exact test, the gather of visible rows,
// the host Adam's rows in gsscale mode) reads memory in runs rather than at random. The order changes no
// Gaussian, only which id each one gets.
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/gaussians.h"

namespace gss {

// The ids of `means` ([N, 3]) sorted by the 63-bit Morton code of each mean in the means' bounding box
// (21 bits per axis); equal codes keep id order, so the result depends only on the means. Non-finite
// coordinates (which init_from_points refuses) sort after every finite mean.
std::vector<uint32_t> morton_order(const std::vector<float>& means);

// g with Gaussian i of the result = Gaussian order[i] of g; `order` must be a permutation of g's ids.
GaussianSet permuted(const GaussianSet& g, const std::vector<uint32_t>& order);

}  // namespace gss

// The whole model in host memory, for offload mode "baseline" (the paper's naive offloading):
// every parameter, Adam moment and densification statistic lives on the host; per step the host
// culls, gathers the visible rows for the device, and runs a dense Adam over every Gaussian.
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "optim/deferred_adam.h"
#include "train/host_appearance.h"

namespace gss {

struct HostModel {
  HostModel(Context& ctx, size_t rows, int K, double sh_tail_scale);

  size_t rows;
  int K;
  // Parameters and moments, [N, width] each: means 3, quats 4, log-scales 3, opacity 1, SH 3K.
  struct Group {
    Group(Context& ctx, size_t rows, uint32_t width, std::vector<double> column_lr_scale = {});
    uint32_t width;
    HostArray param, m, v;
    HostAdam adam;
  };
  Group means, quats, log_scales, opacity, sh;
  std::vector<float> grad2d_sum;       // [N]
  std::vector<uint32_t> grad2d_count;  // [N]
  std::vector<float> screen_size_max;  // [N]
};

// The Gaussians whose 3-sigma footprint may touch the image: a superset of what the device projection
// keeps (bounded by the largest scale and the widest Jacobian the clamp allows), OpenMP over Gaussians.
// Ascending ids. Extra ids cost upload only: the device culls them exactly and they render nothing.
std::vector<uint32_t> host_cull(const HostModel& model, const Camera& cam, float near_plane = 0.01f,
                                float far_plane = 1e10f);

}  // namespace gss

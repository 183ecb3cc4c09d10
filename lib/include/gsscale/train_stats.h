// What a training run reports: per step (gss::StepStats, with the densification's gss::DensifyReport)
// and per evaluation over the test views (gss::EvalResult).
#pragma once
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace gss {

struct DensifyReport {
  uint32_t cloned = 0, split = 0, pruned = 0;  // pruned counts rows of the grown set (children included)
  uint32_t before = 0, after = 0;              // Gaussian counts; after = before + cloned + split - pruned
};

struct StepStats {
  int step = 0;  // steps completed
  double loss = 0, l1 = 0, ssim = 0;
  double psnr = 0;  // of the training view just rendered
  uint64_t device_bytes = 0;  // ledger: device bytes held after the step
  uint32_t gaussians = 0;
  uint32_t visible = 0;  // Gaussians the view sees (offload modes; all of them otherwise)
  uint32_t parts = 1;    // gsscale: parts the view was rendered in (image splitting)
  int sh_degree = 0;
  DensifyReport densify;
  double seconds = 0;  // wall time of this step
};

struct ViewMetrics {
  std::string name;
  double psnr = 0, ssim = 0;
  double lpips = std::numeric_limits<double>::quiet_NaN();  // NaN when the evaluation has no LPIPS
};

struct EvalResult {
  int step = 0;
  double psnr = 0, ssim = 0;  // means over the test views
  // Mean LPIPS (v0.1, AlexNet) over the test views; NaN when it was not computed, and lpips_note says
  // why (turned off, no weights file, a corrupt one, a view under 31x31, the device budget, no test views).
  double lpips = std::numeric_limits<double>::quiet_NaN();
  std::string lpips_note;  // empty when lpips was computed
  std::vector<ViewMetrics> views;
  uint32_t gaussians = 0;
};

}  // namespace gss

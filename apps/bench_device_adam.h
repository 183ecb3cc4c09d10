// `gsscale-bench device-adam`: the device Adam kernels alone (cl/adam.cl) on the tensors of a model of
// `rows` Gaussians, each launch followed by a device wait, against the same process's STREAM triad:
//  - geometry: adam_step_slots over means, log-scales and quaternions (3 + 3 + 4 floats a row), a
//    `visible` fraction of the rows with a gradient, in runs of `run_length` ids (bench_rows.h; the
//    gsscale mode's geometry Adam every step);
//  - geometry_and_cull_check: that geometry step followed by the cull index's check of the moved rows,
//    separate (cull_check's own pass) and fused (adam_geometry_slots), in turn, on a spatially ordered cloud;
//  - appearance: adam_step over opacity (1 float) and SH (48 floats, the SH rest at its own learning
//    rate: period 48, head 3), the device-resident mode's appearance Adam.
// Bytes: p, m and v read and written (24 B a float), the gradient read (dense: 4 B a float; slots: the
// visible rows' floats and 4 B of slot a row).
#pragma once
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace gss::bench {

struct DeviceAdamBenchOptions {
  size_t rows = 1000000;
  double visible = 0.068;
  size_t run_length = 64;
  int repeats = 10;
};

// "geometry", "geometry_and_cull_check" and "appearance" entries (ms: median of `repeats` after one warm-up; GB/s; x
// triad).
nlohmann::json run_device_adam_bench(const std::string& device, const DeviceAdamBenchOptions& o);

}  // namespace gss::bench

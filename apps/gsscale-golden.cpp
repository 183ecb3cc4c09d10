// gsscale-golden IN_DIR OUT_DIR: computes every output and gradient array of a golden set on the OpenCL
// device and writes OUT_DIR/<name>.npy, for comparison with the set's reference arrays.
#include <cstdio>
#include <filesystem>

#include "app_common.h"
#include "core/npy.h"
#include "devtools/golden.h"

int main(int argc, char** argv) {
  CLI::App app("Compute a golden set's outputs and gradients on the OpenCL device", "gsscale-golden");
  std::string in_dir, out_dir, device;
  app.add_option("IN_DIR", in_dir, "golden folder with manifest.json and .npy arrays")->required();
  app.add_option("OUT_DIR", out_dir, "where <name>.npy files are written (created if missing)")->required();
  gss::app::add_device_option(app, device);
  return gss::app::run(app, argc, argv, [&] {
    const gss::GoldenManifest manifest = gss::read_golden_manifest(in_dir);
    gss::Context ctx(device);
    // Everything is computed before anything is written, so a failure leaves OUT_DIR untouched.
    const auto arrays = gss::compute_golden(ctx, manifest);
    std::filesystem::create_directories(out_dir);
    for (const auto& [name, array] : arrays)
      gss::write_npy((std::filesystem::path(out_dir) / (name + ".npy")).string(), array);
    std::printf("%s set %s: wrote %zu arrays to %s (device: %s)\n", manifest.kind.c_str(), in_dir.c_str(),
                arrays.size(), out_dir.c_str(), ctx.device().label.c_str());
  });
}

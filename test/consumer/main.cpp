// gsscale_consumer: checks the installed package from the outside. Prints the version and the OpenCL
// devices, checks that library exceptions are caught as gss::Error across the library boundary, renders a
// small procedural torus to an image buffer and checks it is not empty; writes it to argv[1] if given.
// With --train DIR STEPS it also trains DIR (a COLMAP capture) for STEPS steps and evaluates.
#include <gsscale/gsscale.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
  std::printf("%s %s\n", ok ? "ok  " : "FAIL", what.c_str());
  if (!ok) ++failures;
}

void train(gss::Context& ctx, const std::string& dir, int steps) {
  gss::TrainConfig config;
  config.data_dir = dir;
  config.out_dir = "consumer-train-out";
  config.iterations = steps;
  config.downscale = 4;
  config.sh_degree = 1;
  gss::Trainer trainer(ctx, config);
  for (int i = 0; i < steps; ++i) {
    const gss::StepStats s = trainer.step();
    std::printf("step %d loss %.4f psnr %.2f gaussians %u\n", s.step, s.loss, s.psnr, s.gaussians);
  }
  const gss::EvalResult eval = trainer.evaluate();
  std::printf("eval psnr %.2f ssim %.4f over %zu views\n", eval.psnr, eval.ssim, eval.views.size());
  trainer.save_ply(config.out_dir + "/point_cloud.ply");
  check(gss::read_ply(config.out_dir + "/point_cloud.ply").size() == trainer.gaussian_count(), "trained PLY reads back");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::printf("gsscale %s (headers %s)\n", gss::version().c_str(), GSS_VERSION_STRING);
    check(gss::version() == GSS_VERSION_STRING, "library and header versions agree");
    check(gss::version() == GSS_EXPECTED_VERSION, "library version is the package's (" GSS_EXPECTED_VERSION ")");

    const std::vector<std::string> devices = gss::list_devices();
    for (size_t i = 0; i < devices.size(); ++i) std::printf("device [%zu] %s\n", i, devices[i].c_str());
    check(!devices.empty(), "at least one OpenCL device");
    if (devices.empty()) return 1;

    // Exceptions thrown inside the library are caught by their public types here.
    try {
      gss::read_ply("/nonexistent/gsscale-consumer.ply");
      check(false, "read_ply of a missing file throws");
    } catch (const gss::InputError& e) {
      check(std::string(e.what()).find("gsscale-consumer.ply") != std::string::npos, "gss::InputError names the file");
    }
    try {
      gss::Context bad("no such device, surely");
      check(false, "a device spec matching nothing throws");
    } catch (const gss::Error& e) {
      check(true, std::string("gss::Error for a bad device spec: ") + e.what());
    }

    gss::Context ctx;
    std::printf("rendering on %s\n", ctx.device().label.c_str());
    const gss::GaussianSet gaussians = gss::make_torus_scene(2000, 1, 7);
    const gss::Camera camera = gss::orbit_cameras(gss::scene_bounds(gaussians), 1, 64, 48)[0];
    const gss::DeviceScene scene = gss::upload_scene(ctx, gaussians);
    gss::RenderSettings settings;
    settings.background = {0.f, 0.f, 0.f};
    const gss::Image image = gss::render_image(ctx, scene, camera, settings);

    check(image.width == 64 && image.height == 48 && image.channels == 3, "image is 64x48 RGB");
    check(image.pixels.size() == size_t(64) * 48 * 3, "pixel buffer holds 64*48*3 floats");
    size_t lit = 0;
    bool finite = true;
    for (size_t p = 0; p < image.pixels.size() / 3; ++p) {
      const float* rgb = &image.pixels[p * 3];
      finite = finite && std::isfinite(rgb[0]) && std::isfinite(rgb[1]) && std::isfinite(rgb[2]);
      if (rgb[0] + rgb[1] + rgb[2] > 0.05f) ++lit;
    }
    std::printf("%zu of %d pixels lit, peak device memory %s\n", lit, 64 * 48,
                gss::format_bytes(ctx.ledger().peak(gss::Residency::device)).c_str());
    check(finite, "every pixel is finite");
    check(lit > size_t(64 * 48) / 20 && lit < size_t(64 * 48), "the torus covers part of the image");

    if (argc > 1 && std::string(argv[1]) != "--train") {
      gss::write_image(argv[1], image);
      const gss::Image back = gss::read_image(argv[1]);
      check(back.width == 64 && back.height == 48, std::string("wrote ") + argv[1]);
    }
    if (argc > 3 && std::string(argv[1]) == "--train") train(ctx, argv[2], std::atoi(argv[3]));
  } catch (const gss::Error& e) {
    std::printf("FAIL gss::Error: %s\n", e.what());
    return 1;
  }
  std::printf("%s\n", failures ? "consumer: FAILED" : "consumer: all checks passed");
  return failures ? 1 : 0;
}

// Train a COLMAP capture, then render one of its test views: the complete example of docs/api.md (the
// ctest test package:consumer builds and runs this file against the installed package, and
// package:docs-example checks that docs/api.md shows it verbatim).
#include <gsscale/gsscale.h>

#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s COLMAP_CAPTURE_DIR [STEPS]\n", argv[0]);
    return 2;
  }
  try {
    std::printf("gsscale %s\n", gss::version().c_str());
    for (const std::string& d : gss::list_devices()) std::printf("  %s\n", d.c_str());

    gss::Context ctx;  // first GPU, else first CPU device; gss::Context("1") or GSS_DEVICE=1 to choose

    // Train a COLMAP capture (DIR/sparse/0 or DIR/sparse, DIR/images).
    gss::TrainConfig config;
    config.data_dir = argv[1];
    config.out_dir = "out";
    config.iterations = argc > 2 ? std::atoi(argv[2]) : 2000;
    config.downscale = 2;                                 // DIR/images_2, or resized once and cached
    config.offload = gss::TrainConfig::Offload::gsscale;  // appearance + its Adam in host memory
    gss::Trainer trainer(ctx, config);

    gss::TrainCallbacks callbacks;
    callbacks.on_step = [](const gss::StepStats& s) {
      if (s.step % 100 == 0) std::printf("step %d  loss %.4f  psnr %.2f  %u Gaussians\n", s.step, s.loss, s.psnr, s.gaussians);
    };
    callbacks.on_eval = [](const gss::EvalResult& r) { std::printf("test PSNR %.2f  SSIM %.4f\n", r.psnr, r.ssim); };
    trainer.train(callbacks);  // writes out/point_cloud.ply, out/checkpoint/, metrics.json, train.csv
    // By hand instead: trainer.step() as often as you like, then trainer.evaluate(), trainer.save_ply(path).

    // Render the first test view of the trained model to an image buffer.
    const gss::GaussianSet model = gss::read_ply("out/point_cloud.ply");  // or trainer.gaussians()
    const gss::DeviceScene scene = gss::upload_scene(ctx, model);
    const gss::Dataset& data = trainer.dataset();
    const gss::Camera camera = data.view(data.test_views().empty() ? 0 : data.test_views()[0]).camera;
    gss::RenderSettings settings;  // background {0,0,0}, all SH degrees
    const gss::Image rgb = gss::render_image(ctx, scene, camera, settings);  // [H, W, 3] floats, linear
    gss::write_image("view.png", rgb);
    std::printf("wrote view.png (%dx%d) of %zu Gaussians\n", rgb.width, rgb.height, model.size());
  } catch (const gss::Error& e) {  // every library exception; gss::InputError for bad files or values
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}

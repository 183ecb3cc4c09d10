// gsscale_make_capture OUT_DIR: a tiny synthetic COLMAP capture through the gsscale::synth component, for
// the train-and-render example to train on (package:consumer).
#include <gsscale/synth.h>

#include <cstdio>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  try {
    gss::synth::SynthOptions options;
    options.scene = "object";
    options.out_dir = argv[1];
    options.views = 8;
    options.width = 96;
    options.height = 64;
    options.force = true;
    const gss::synth::SynthReport r = gss::synth::generate_capture(options);
    std::printf("%s: %d views %dx%d, %zu points3D\n", r.scene.c_str(), r.views, r.width, r.height, r.points3d);
  } catch (const gss::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}

// gsscale-synth: synthetic COLMAP captures (object, room, city-aerial) ray traced with Embree.
#include <charconv>
#include <cstdio>
#include <string>

#include <gsscale/errors.h>
#include <gsscale/synth.h>

#include "app_common.h"

namespace {

// "WxH": two decimal integers that fit an int, nothing around them (sscanf's %d would take "+5", " 5" and
// overflow silently, so a typo could reach the range check as a different number).
bool parse_size(const std::string& s, int* w, int* h) {
  const char* end = s.data() + s.size();
  auto r = std::from_chars(s.data(), end, *w);
  if (r.ec != std::errc() || r.ptr == end || *r.ptr != 'x') return false;
  r = std::from_chars(r.ptr + 1, end, *h);
  return r.ec == std::errc() && r.ptr == end;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Generate a synthetic COLMAP capture: images/, sparse/0 (PINHOLE, real tracks), scene.json",
               "gsscale-synth"};
  gss::synth::SynthOptions o;
  std::string size = "320x240";
  bool list = false;
  app.add_option("scene", o.scene, "object | room | city-aerial");
  app.add_option("--out", o.out_dir, "output folder (built beside it, then renamed into place)");
  app.add_option("--views", o.views, "number of views (default: the scene's own)");
  app.add_option("--size", size, "image size WxH (default 320x240)");
  app.add_option("--effects", o.effects,
                 "effects: a list replacing the scene's preset (direct,shadows,aa=8), edits to it (+ao,-shadows), "
                 "'none' or 'preset'; see --list-effects");
  app.add_option("--seed", o.seed, "random seed (same seed, same bytes)");
  app.add_option("--blocks", o.blocks, "city-aerial: number of city blocks (default 1)");
  app.add_flag("--text", o.text, "also write the text model (cameras.txt, images.txt, points3D.txt)");
  app.add_flag("--force", o.force, "replace a non-empty output folder");
  app.add_flag("--list-effects", list, "print the effects with a one-line description and exit");
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "no progress or summary");

  return gss::app::run(app, argc, argv, [&] {
    if (list) {
      std::fputs(gss::synth::describe_effects().c_str(), stdout);
      return;
    }
    if (o.scene.empty()) throw gss::InputError("a SCENE is required (object, room or city-aerial)");
    int w = 0, h = 0;
    if (!parse_size(size, &w, &h)) throw gss::InputError("--size '" + size + "': expected WxH, e.g. 320x240");
    o.width = w;
    o.height = h;
    if (!quiet)
      o.on_view = [](size_t done, size_t total) {
        std::fprintf(stderr, "\rgsscale-synth: rendered %zu/%zu views%s", done, total, done == total ? "\n" : "");
      };
    const gss::synth::SynthReport r = gss::synth::generate_capture(o);
    if (!quiet) {
      std::printf("%s: %d views %dx%d, effects %s\n", r.scene.c_str(), r.views, r.width, r.height, r.effects.c_str());
      std::printf("  %zu triangles, %zu points3D (%zu sampled), %zu observations, visible fraction per view %.3f "
                  "(%.3f..%.3f)\n",
                  r.triangles, r.points3d, r.sampled_points, r.observations, r.visible_fraction_mean,
                  r.visible_fraction_min, r.visible_fraction_max);
      std::printf("  %.2f s total, %.3f s per image, %.2f Mrays/s\n", r.total_seconds, r.total_seconds / r.views,
                  r.rays_per_second * 1e-6);
      if (r.background)
        std::printf("  background %.6f,%.6f,%.6f in every image: train with --background %.6f,%.6f,%.6f\n",
                    (*r.background)[0], (*r.background)[1], (*r.background)[2], (*r.background)[0],
                    (*r.background)[1], (*r.background)[2]);
      std::printf("  wrote %s\n", o.out_dir.c_str());
    }
  });
}

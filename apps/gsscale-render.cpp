// gsscale-render: pictures of a Gaussian scene (a 3DGS PLY or the procedural torus) from one orbit view,
// a turntable of orbit views (around the scene's bounds, or along a capture's own cameras), or the camera of
// an image in a COLMAP model.
#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gsscale/context.h>
#include <gsscale/dataset.h>
#include <gsscale/errors.h>
#include <gsscale/image.h>
#include <gsscale/render.h>
#include <gsscale/scene.h>

#include "app_common.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app("Render a Gaussian scene to PNG images", "gsscale-render");
  std::string ply, colmap_dir, colmap_image, out;
  size_t torus_count = 0;
  int orbit_frames = 0, width = 640, height = 480, sh_degree = -1;
  std::vector<float> background = {0, 0, 0};
  std::string up_axis = "-y";
  std::string device;

  auto* ply_opt = app.add_option("--ply", ply, "3DGS PLY file (Inria layout)")->check(CLI::ExistingFile);
  auto* torus_opt =
      app.add_option("--torus", torus_count, "render the procedural SH-coloured torus of N Gaussians instead")
          ->check(CLI::PositiveNumber);
  ply_opt->excludes(torus_opt);
  auto* colmap_opt = app.add_option("--colmap", colmap_dir, "COLMAP model folder (or capture root with sparse/0): render from one of its cameras");
  auto* image_opt = app.add_option("--image", colmap_image, "image name in the COLMAP model whose camera to use");
  colmap_opt->needs(image_opt);
  image_opt->needs(colmap_opt);
  auto* orbit_opt = app.add_option("--orbit", orbit_frames, "render N views around the scene into the --out folder")
                        ->check(CLI::PositiveNumber);
  orbit_opt->excludes(colmap_opt);
  std::string orbit_from;
  app.add_option("--orbit-from", orbit_from,
                 "take the orbit's centre, axis, distance, elevation and field of view from the cameras of this "
                 "capture (what --data takes in gsscale-train), so the frames stay where the training views were")
      ->needs(orbit_opt);
  app.add_option("--out", out, "output PNG file, or folder with --orbit (frame_000.png, ...)")->required();
  app.add_option("--width", width, "image width in pixels")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--height", height, "image height in pixels")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--sh-degree", sh_degree, "SH degree to evaluate (default: all the scene has)")
      ->check(CLI::Range(0, 3));
  app.add_option("--background", background, "background colour R,G,B in 0..1 (default 0,0,0)")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--up", up_axis,
                 "the scene's up axis, which the orbit circles: -y for COLMAP-style scenes, +z for Blender-made ones")
      ->check(CLI::IsMember({"+x", "-x", "+y", "-y", "+z", "-z"}))
      ->capture_default_str();
  gss::app::add_device_option(app, device);

  return gss::app::run(app, argc, argv, [&] {
    if (ply.empty() && torus_count == 0) throw gss::InputError("give a scene: --ply FILE or --torus N");
    if (background.size() != 3) throw gss::InputError("--background wants three values R,G,B");

    const gss::GaussianSet gaussians = ply.empty() ? gss::make_torus_scene(torus_count, 3, 1) : gss::read_ply(ply);
    const gss::Bounds bounds = gss::scene_bounds(gaussians);
    // Without --orbit the single view is orbit camera 0: the scene seen from its -Z side, slightly above.
    std::array<float, 3> up{};
    up[static_cast<size_t>(up_axis[1] - 'x')] = up_axis[0] == '+' ? 1.0f : -1.0f;
    std::vector<gss::Camera> cameras =
        orbit_from.empty() ? gss::orbit_cameras(bounds, orbit_frames > 0 ? orbit_frames : 1, width, height, 60, 20, up)
                           : gss::orbit_from_cameras(gss::Dataset::open(orbit_from).cameras(), orbit_frames, width,
                                                     height);
    if (!colmap_dir.empty()) cameras = {gss::colmap_camera(colmap_dir, colmap_image)};  // at the model's size

    gss::Context ctx(device);
    const int evaluated_degree = sh_degree < 0 ? gaussians.sh_degree : std::min(sh_degree, gaussians.sh_degree);
    std::printf("rendering %zu Gaussians (SH degree %d) on %s\n", gaussians.size(), evaluated_degree,
                ctx.device().label.c_str());
    const gss::DeviceScene scene = gss::upload_scene(ctx, gaussians);
    gss::RenderSettings settings;
    settings.background = {background[0], background[1], background[2]};
    settings.sh_degree = sh_degree;

    if (orbit_frames == 0) {
      const fs::path parent = fs::path(out).parent_path();
      if (!parent.empty()) fs::create_directories(parent);
      gss::write_image(out, gss::render_image(ctx, scene, cameras[0], settings));
      std::printf("wrote %s\n", out.c_str());
      return;
    }
    fs::create_directories(out);
    std::string first, last;
    for (size_t i = 0; i < cameras.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03zu.png", i);
      const std::string path = (fs::path(out) / name).string();
      gss::write_image(path, gss::render_image(ctx, scene, cameras[i], settings));
      (i == 0 ? first : last) = name;
    }
    std::printf("wrote %zu frames to %s/ (%s%s%s)\n", cameras.size(), out.c_str(), first.c_str(),
                last.empty() ? "" : " .. ", last.c_str());
  });
}

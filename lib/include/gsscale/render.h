// Rendering a view to an image buffer:
//
//   gss::DeviceScene scene = gss::upload_scene(ctx, gaussians);      // host GaussianSet -> device
//   gss::RenderSettings settings;                                      // background, SH degree, ...
//   gss::Image rgb = gss::render_image(ctx, scene, camera, settings);  // [H, W, 3] float, linear, unclamped
//   gss::write_image("view.png", rgb);                                 // clamps to [0, 1]
#pragma once
#include "core/camera.h"
#include "core/image_io.h"
#include "gsscale/context.h"
#include "gsscale/scene.h"
#include "render/render_image.h"
#include "render/renderer.h"

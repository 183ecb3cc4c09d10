// One view of a scene as a host image: the forward pass plus the download, for apps and scripts that
// only want pictures (no gradients, so the Frame is dropped).
#pragma once
#include "core/camera.h"
#include "core/image_io.h"
#include "render/renderer.h"
#include "runtime/context.h"
#include "gsscale/export.h"

namespace gss {

// Renders `cam` and returns the RGB image [H, W, 3] (linear, unclamped; write_image clamps).
GSS_API Image render_image(Context& ctx, const DeviceScene& scene, const Camera& cam, const RenderSettings& settings);

}  // namespace gss

#include "render/render_image.h"

namespace gss {

Image render_image(Context& ctx, const DeviceScene& scene, const Camera& cam, const RenderSettings& settings) {
  const Frame frame = render_forward(ctx, scene, cam, settings);
  Image image;
  image.width = frame.image.width;
  image.height = frame.image.height;
  image.channels = 3;
  image.pixels = download_render(frame);
  return image;
}

}  // namespace gss

// The public rendering entry points (gsscale/render.h): a DeviceScene owns its SceneBuffers; a picture
// is the forward pass plus the download (no gradients, so the Frame is dropped).
#include "gsscale/render.h"

#include "render/renderer.h"

namespace gss {

DeviceScene::DeviceScene(std::unique_ptr<SceneBuffers> buffers) : buffers_(std::move(buffers)) {}
DeviceScene::DeviceScene(DeviceScene&&) noexcept = default;
DeviceScene& DeviceScene::operator=(DeviceScene&&) noexcept = default;
DeviceScene::~DeviceScene() = default;

uint32_t DeviceScene::size() const { return buffers_->n; }
int DeviceScene::sh_degree() const { return buffers_->sh_degree; }

DeviceScene upload_scene(Context& ctx, const GaussianSet& gaussians) {
  return DeviceScene(std::make_unique<SceneBuffers>(upload_scene_buffers(ctx, gaussians)));
}

Image render_image(Context& ctx, const DeviceScene& scene, const Camera& cam, const RenderSettings& settings) {
  const Frame frame = render_forward(ctx, scene.buffers(), cam, settings);
  Image image;
  image.width = frame.image.width;
  image.height = frame.image.height;
  image.channels = 3;
  image.pixels = download_render(frame);
  return image;
}

}  // namespace gss

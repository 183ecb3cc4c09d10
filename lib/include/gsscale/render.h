// Rendering a view to an image buffer:
//
//   gss::DeviceScene scene = gss::upload_scene(ctx, gaussians);      // host GaussianSet -> device
//   gss::RenderSettings settings;                                      // background, SH degree, ...
//   gss::Image rgb = gss::render_image(ctx, scene, camera, settings);  // [H, W, 3] float, linear, unclamped
//   gss::write_image("view.png", rgb);                                 // clamps to [0, 1]
#pragma once
#include <array>
#include <cstdint>
#include <memory>

#include "gsscale/camera.h"
#include "gsscale/context.h"
#include "gsscale/export.h"
#include "gsscale/gaussians.h"
#include "gsscale/image.h"

namespace gss {

struct ProjectParams {
  float eps2d = 0.3f;       // added to the 2D covariance's diagonal (pixels^2): the low-pass filter of 3DGS
  float near_plane = 0.01f;  // camera-space depths outside [near, far] are culled
  float far_plane = 1e10f;
};

// Which tiles of a Gaussian's radius box get an intersection. radius_box is gsplat's rule (what the golden
// sets record); alpha_reach also drops the tiles where no pixel centre can reach alpha >= 1/255, which
// the rasterizer would skip anyway: same image and gradients, fewer (tile, Gaussian) pairs.
enum class TileCulling { radius_box, alpha_reach };

// [x0, x1) x [y0, y1) in a view's pixels; empty means the whole view.
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  bool operator==(const PixelRect& o) const { return x0 == o.x0 && y0 == o.y0 && x1 == o.x1 && y1 == o.y1; }
};

struct RenderSettings {
  std::array<float, 3> background = {0.f, 0.f, 0.f};
  int sh_degree = -1;  // degree evaluated; -1 = all the scene has
  ProjectParams projection;
  TileCulling tile_culling = TileCulling::alpha_reach;  // radius_box reproduces gsplat's intersection lists
  // Empty: the whole view; else only this window, its origin on the 16-pixel tile grid (the image is its
  // size, its pixels those of the whole render there).
  PixelRect window;
};

struct SceneBuffers;  // the device arrays, defined in the library

// A scene's free parameters on one Context's device. Movable, not copyable; must not outlive the Context.
class GSS_API DeviceScene {
 public:
  explicit DeviceScene(std::unique_ptr<SceneBuffers> buffers);
  DeviceScene(DeviceScene&&) noexcept;
  DeviceScene& operator=(DeviceScene&&) noexcept;
  ~DeviceScene();

  uint32_t size() const;  // Gaussians
  int sh_degree() const;  // degree of the stored coefficients
  const SceneBuffers& buffers() const { return *buffers_; }

 private:
  std::unique_ptr<SceneBuffers> buffers_;
};

// Uploads a scene; throws gss::InputError when a value is NaN or infinite (naming the Gaussian and field),
// the SH degree is not in 0..3 or the arrays disagree in size.
GSS_API DeviceScene upload_scene(Context& ctx, const GaussianSet& gaussians);

// Renders `cam` and returns the RGB image [H, W, 3] (linear, unclamped; write_image clamps). Throws
// gss::Error for a window that is not tile-aligned inside the view.
GSS_API Image render_image(Context& ctx, const DeviceScene& scene, const Camera& cam, const RenderSettings& settings);

}  // namespace gss

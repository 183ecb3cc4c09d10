// The whole float64 pipeline (project -> SH -> bin -> raster) and its end-to-end VJP, composed from the
// stage references. The authority for end-to-end kernel tests and the small_raster golden set.
#pragma once
#include <vector>

#include "reference/project_ref.h"
#include "reference/raster_ref.h"
#include "reference/sh_ref.h"

namespace gss::ref {

struct Scene {                          // N Gaussians, free parameters
  std::vector<double> means;            // [N, 3]
  std::vector<double> quats;            // [N, 4]
  std::vector<double> log_scales;       // [N, 3]
  std::vector<double> opacity_logits;   // [N]
  std::vector<double> sh_coeffs;        // [N, K, 3]
  int K = 1;                            // coefficients stored per Gaussian
  int sh_degree = 0;                    // degree evaluated
};

struct Render {
  Projection projection;
  Splats2D splats;      // colors are the SH colours; opacities = sigmoid(logits)
  TileBins bins;
  RasterImage image;
};

Render render_fwd(const Scene& scene, const Camera& cam, const double background[3],
                  const ProjectParams& params = {});

struct SceneGrads {
  std::vector<double> v_means, v_quats, v_log_scales, v_opacity_logits, v_sh_coeffs;
  RasterGrads raster;  // the 2D gradients on the way
};

SceneGrads render_bwd(const Scene& scene, const Camera& cam, const double background[3],
                      const ProjectParams& params, const std::vector<double>& v_render,
                      const std::vector<double>& v_alpha);

}  // namespace gss::ref

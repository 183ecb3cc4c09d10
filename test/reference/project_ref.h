// Float64 reference of the projection stage (gsplat 1.5.3 _fully_fused_projection, pinhole): 3D covariance
// from the normalized quaternion and exp(log-scale), EWA with the clamped Jacobian, eps2d dilation,
// near/far culling, conic and per-axis radius. Plain loops; shares no code with the kernels.
#pragma once
#include <vector>

#include "reference/camera_ref.h"

namespace gss::ref {

struct ProjectParams {
  double eps2d = 0.3;
  double near_plane = 0.01;
  double far_plane = 1e10;
};

struct Projection {               // one camera, N Gaussians
  std::vector<double> covars3d;   // [N, 3, 3] world frame
  std::vector<double> means2d;    // [N, 2] pixel coordinates (pixel centres at j + 0.5)
  std::vector<double> depths;     // [N] camera-space z
  std::vector<double> conics;     // [N, 3] (inv00, inv01, inv11) of the dilated 2D covariance
  std::vector<int> radii;         // [N, 2] per-axis pixel radius; (0, 0) = culled
};

Projection project_fwd(const std::vector<double>& means,       // [N, 3]
                       const std::vector<double>& quats,       // [N, 4] (w, x, y, z), unnormalized
                       const std::vector<double>& log_scales,  // [N, 3]
                       const Camera& cam, const ProjectParams& params = {});

struct ProjectGrads {
  std::vector<double> v_means;       // [N, 3]
  std::vector<double> v_quats;       // [N, 4] w.r.t. the unnormalized quaternion
  std::vector<double> v_log_scales;  // [N, 3]
};

// VJP of project_fwd: cotangents on means2d, conics and depths (ignored for culled Gaussians). Gradients
// through the Jacobian clamp follow torch.clamp (zero outside the range).
ProjectGrads project_bwd(const std::vector<double>& means, const std::vector<double>& quats,
                         const std::vector<double>& log_scales, const Camera& cam,
                         const ProjectParams& params,
                         const std::vector<double>& v_means2d,  // [N, 2]
                         const std::vector<double>& v_conics,   // [N, 3]
                         const std::vector<double>& v_depths);  // [N]

// Camera centre in world coordinates, inverse(viewmat)[:3, 3] (as gsplat computes campos).
void camera_center(const Camera& cam, double out[3]);

}  // namespace gss::ref

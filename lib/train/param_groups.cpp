#include "train/param_groups.h"

#include <cmath>

namespace gss {

const std::array<ParamGroup, 5> kParamGroups{{
    {"means", 3, true,
     [](const TrainConfig& c, float scene_scale, int step) {
       // gsplat: ExponentialLR with gamma = final_factor^(1 / iterations), stepped once per step.
       const double t = c.iterations > 0 ? double(step) / c.iterations : 0.0;
       return GroupLr{float(c.means_lr * scene_scale * std::pow(double(c.means_lr_final_factor), t))};
     },
     &SceneBuffers::means, &TrainableScene::means_adam, &HostModel::means,
     [](const SceneGrads& g) -> const Buffer& { return g.geometry.v_means; }, &ViewGrads::v_means},
    {"quats", 4, true, [](const TrainConfig& c, float, int) { return GroupLr{c.quats_lr}; }, &SceneBuffers::quats,
     &TrainableScene::quats_adam, &HostModel::quats,
     [](const SceneGrads& g) -> const Buffer& { return g.geometry.v_quats; }, &ViewGrads::v_quats},
    {"log_scales", 3, true, [](const TrainConfig& c, float, int) { return GroupLr{c.scales_lr}; },
     &SceneBuffers::log_scales, &TrainableScene::log_scales_adam, &HostModel::log_scales,
     [](const SceneGrads& g) -> const Buffer& { return g.geometry.v_log_scales; }, &ViewGrads::v_log_scales},
    {"opacity", 1, false, [](const TrainConfig& c, float, int) { return GroupLr{c.opacities_lr}; },
     &SceneBuffers::opacity_logits, &TrainableScene::opacity_adam, &HostModel::opacity,
     [](const SceneGrads& g) -> const Buffer& { return g.geometry.v_opacity_logits; }, nullptr},
    {"sh", 0, false,
     [](const TrainConfig& c, float, int) {
       return GroupLr{c.sh0_lr, 3, c.shN_lr};
     },
     &SceneBuffers::sh_coeffs, &TrainableScene::sh_adam, &HostModel::sh,
     [](const SceneGrads& g) -> const Buffer& { return g.v_sh_coeffs; }, nullptr},
}};

AdamParams adam_params(const GroupLr& lr, uint32_t row_width) {
  AdamParams p{lr.lr};
  if (lr.head == 0) return p;
  p.period = row_width;
  p.head = lr.head;
  p.tail_lr = lr.tail_lr;
  return p;
}

}  // namespace gss

// The model's five parameter groups in one table, in the order every offload mode walks them (and Adam
// updates them): name, row width, learning rate by step, and where each mode keeps the group and finds
// its gradient. A changed rate or a new group is written here once.
#pragma once
#include <array>
#include <cstdint>

#include "gsscale/train_config.h"
#include "optim/adam.h"
#include "render/renderer.h"
#include "train/host_model.h"
#include "train/image_split.h"
#include "train/model.h"

namespace gss {

// A group's learning rate at a step: `lr` on the first `head` columns of a row, `tail_lr` on the rest (SH:
// DC at sh0_lr, the higher bands at shN_lr); head = 0 means one rate for the whole row.
struct GroupLr {
  float lr = 0.f;
  uint32_t head = 0;
  float tail_lr = 0.f;
};

struct ParamGroup {
  const char* name;  // the checkpoint's moment prefix: means, quats, log_scales, opacity, sh
  uint32_t width;    // floats a row; 0 for SH: 3K, by the run's degree
  bool geometry;     // gsscale keeps it (and its moments) on the device; else in the host appearance
  // The rate at 0-based step `step` (only the means' decays; scene_scale scales it).
  GroupLr (*lr)(const TrainConfig& config, float scene_scale, int step);
  Buffer SceneBuffers::*param;                     // device-resident parameters
  AdamState TrainableScene::*adam;                 // device-resident moments
  HostModel::Group HostModel::*host;               // baseline: the host model's group
  const Buffer& (*scene_grad)(const SceneGrads&);  // none and baseline: the backward's gradient
  Buffer ViewGrads::*view_grad;                    // gsscale, geometry only: the visible rows' gradient

  uint32_t row_width(int K) const { return width ? width : 3 * uint32_t(K); }
};

// means, quats, log_scales, opacity, sh.
extern const std::array<ParamGroup, 5> kParamGroups;
enum ParamGroupIndex : size_t { kMeansGroup, kQuatsGroup, kLogScalesGroup, kOpacityGroup, kShGroup };

// The device Adam's parameters for a rate over rows of `row_width` floats.
AdamParams adam_params(const GroupLr& lr, uint32_t row_width);

}  // namespace gss

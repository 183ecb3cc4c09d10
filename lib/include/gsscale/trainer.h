// gss::Trainer: trains a COLMAP capture to a 3DGS model (gsplat/Inria recipe). gss::TrainConfig holds the
// run's settings (data_dir, out_dir, iterations, learning rates, densification, offload mode);
// step() / evaluate() / save_ply() / save_checkpoint() drive a run by hand, train(callbacks) runs it whole
// with progress (on_step) and evaluation (on_eval) callbacks and a stop flag.
#pragma once
#include "gsscale/context.h"
#include "gsscale/dataset.h"
#include "gsscale/scene.h"
#include "train/trainer.h"

// The gsscale library: include this one header (or the gsscale/<part>.h ones it lists) and link
// gsscale::gsscale (find_package(gsscale CONFIG REQUIRED)). Guide, threading rules and what is stable:
// docs/api.md. The synth component has its own header, gsscale/synth.h.
#pragma once
#include "gsscale/camera.h"
#include "gsscale/context.h"
#include "gsscale/dataset.h"
#include "gsscale/devices.h"
#include "gsscale/errors.h"
#include "gsscale/evaluate.h"
#include "gsscale/export.h"
#include "gsscale/gaussians.h"
#include "gsscale/image.h"
#include "gsscale/ledger.h"
#include "gsscale/log.h"
#include "gsscale/orbit.h"
#include "gsscale/ply.h"
#include "gsscale/procedural.h"
#include "gsscale/render.h"
#include "gsscale/scene.h"
#include "gsscale/train_config.h"
#include "gsscale/train_stats.h"
#include "gsscale/trainer.h"
#include "gsscale/version.h"

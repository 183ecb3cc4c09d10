// gss::Dataset: a COLMAP capture (sparse/0 or sparse, images/) as training views: pinhole cameras scaled to
// the chosen resolution, a train/test split, the SfM points and lazily decoded images behind a
// memory-capped cache (gss::Dataset::open(dir, gss::DatasetOptions{...})).
#pragma once
#include "core/camera.h"
#include "core/image_io.h"
#include "gsscale/errors.h"
#include "train/dataset.h"

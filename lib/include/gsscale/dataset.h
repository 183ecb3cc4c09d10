// COLMAP captures. gss::Dataset: a capture (sparse/0 or sparse, images/) as training views: pinhole
// cameras scaled to the chosen resolution, a train/test split, the SfM points and lazily decoded images
// behind a memory-capped cache (gss::Dataset::open(dir, gss::DatasetOptions{...})).
// gss::colmap_camera: the camera of one image of a COLMAP model, at the model's own resolution.
#pragma once
#include <string>

#include "core/camera.h"
#include "core/image_io.h"
#include "gsscale/errors.h"
#include "gsscale/export.h"
#include "train/dataset.h"

namespace gss {

// The pinhole camera of the image named `image_name` in the COLMAP model at `dir` (a model folder, or a
// capture root with sparse/0 or sparse), at the size the model gives it. Throws gss::InputError when the
// model cannot be read, has no such image (the message lists some it has), or the camera is distorted.
GSS_API Camera colmap_camera(const std::string& dir, const std::string& image_name);

}  // namespace gss

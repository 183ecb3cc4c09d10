// COLMAP sparse-model writer (binary and text), the counterpart of colmap.h: what it writes reads back
// through read_colmap_model with the same cameras, poses, 2D points and tracks.
#pragma once
#include <string>

#include "core/colmap.h"

namespace gss {

// Write cameras/images/points3D into an existing folder `dir` (.bin or .txt). Each file goes through a
// temporary name and a rename. Throws gss::Error naming the path on failure.
void write_colmap_binary(const ColmapModel& model, const std::string& dir);
void write_colmap_text(const ColmapModel& model, const std::string& dir);

// The whole model folder at once: written into "<dir>.tmp-XXXXXX" beside `dir`, then renamed into place,
// so a reader sees either no model or a complete one. `dir` must not exist or be empty. Binary always;
// the text copy too when `text` is set. Throws gss::Error (nothing is left behind on failure).
void write_colmap_model(const ColmapModel& model, const std::string& dir, bool text = false);

}  // namespace gss

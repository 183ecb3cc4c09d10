// 3DGS PLY files in the Inria layout: x y z [nx ny nz] f_dc_0..2 f_rest_0..(3K-4) opacity scale_0..2
// rot_0..3, float32, binary little-endian (ASCII also read). f_rest is channel-major in the file (all R
// coefficients, then G, then B); GaussianSet::sh_coeffs is coefficient-major, so the reader transposes.
#pragma once
#include <string>

#include "gsscale/gaussians.h"
#include "gsscale/export.h"

namespace gss {

// Throws gss::InputError naming the file and the problem (not a PLY, missing/unknown property, wrong
// element count, truncated body, SH rest count that is not 3((d+1)^2-1) for d in 0..3, NaN/inf values).
GSS_API GaussianSet read_ply(const std::string& path);

// Writes the Inria layout (normals written as zeros) atomically: temp file, then rename.
GSS_API void write_ply(const std::string& path, const GaussianSet& gaussians);

}  // namespace gss

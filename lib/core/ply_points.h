// Plain point clouds in PLY (x y z, red green blue as uchar), such as the sparse_pc.ply nerfstudio writes
// beside a transforms.json converted from COLMAP: the initial points of such a capture.
#pragma once
#include <string>

#include "gsscale/dataset.h"

namespace gss {

// The vertices' positions and colours; other properties are ignored. Throws gss::InputError naming the
// file and the problem, with the same header and size checks as read_ply.
PointCloud read_ply_points(const std::string& path);

}  // namespace gss

// The cull index's check of moved Gaussians against their cells' bounds (cl/cull_cell.cl): what an optimizer
// needs to run that check itself as it moves the rows (adam_geometry_slots; CullIndex::moved_rows_check).
#pragma once
#include "runtime/buffer.h"

namespace gss {

struct CellCheck {
  const Buffer* cell_of;  // [rows] uint: the cell of each Gaussian
  const Buffer* bounds;   // [cells, 2] float4: (box low, log-scale limit), (box high, always)
  Buffer* dirty;          // [cells] uint: set to 1 where a Gaussian left its cell's bounds (refit)
};

}  // namespace gss

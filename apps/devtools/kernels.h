// The developer tools' OpenCL kernels (cl/devtools/), embedded in gsscale_devtools rather than the
// library, and made known to the library's program cache under "devtools/<file>.cl".
#pragma once

namespace gss::devtools {

// Idempotent; call before the first kernel lookup of a devtools source.
void register_kernels();

}  // namespace gss::devtools

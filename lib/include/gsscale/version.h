// gsscale's version: GSS_VERSION_* are the version of these headers (from the CMake project version,
// generated into gsscale/version_config.h); gss::version() is the version of the library linked in.
#pragma once
#include <string>

#include "gsscale/export.h"
#include "gsscale/version_config.h"

namespace gss {

// "MAJOR.MINOR.PATCH" of the library, e.g. "0.1.0".
GSS_API std::string version();

}  // namespace gss

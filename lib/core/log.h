// The library's messages outside exceptions (gsscale/log.h): log() hands one to the sink set_log_sink chose.
#pragma once
#include <string_view>

#include "gsscale/log.h"

namespace gss {

void log(LogLevel level, std::string_view message);

}  // namespace gss

// Where the library's own messages go: the few it writes outside an exception (a COLMAP capture's
// unregistered images, a timeline that could not be written on the way out of Trainer::train). By default
// they go to stderr, one line each ("warning: ..." for a warning); set_log_sink sends them elsewhere.
#pragma once
#include <functional>
#include <string_view>

#include "gsscale/export.h"

namespace gss {

enum class LogLevel { info, warning, error };

// Receives one message (no trailing newline) at a time; calls may come from any thread, one at a time.
using LogSink = std::function<void(LogLevel level, std::string_view message)>;

// Replaces the sink for the whole process; an empty function restores the default (stderr). Thread-safe.
GSS_API void set_log_sink(LogSink sink);

}  // namespace gss

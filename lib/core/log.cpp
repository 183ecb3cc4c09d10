// The log sink (gsscale/log.h). The default writes what the library wrote to stderr before there was a
// sink: the message on a line, a warning prefixed "warning: ", an error "gsscale: ".
#include "core/log.h"

#include <cstdio>
#include <mutex>
#include <string>
#include <utility>

namespace gss {
namespace {

std::mutex& sink_mutex() {
  static std::mutex m;
  return m;
}

LogSink& current_sink() {
  static LogSink sink;
  return sink;
}

void write_stderr(LogLevel level, std::string_view message) {
  const char* prefix = level == LogLevel::warning ? "warning: " : level == LogLevel::error ? "gsscale: " : "";
  std::fprintf(stderr, "%s%.*s\n", prefix, static_cast<int>(message.size()), message.data());
}

}  // namespace

void set_log_sink(LogSink sink) {
  std::lock_guard<std::mutex> lock(sink_mutex());
  current_sink() = std::move(sink);
}

void log(LogLevel level, std::string_view message) {
  std::lock_guard<std::mutex> lock(sink_mutex());  // one message at a time, as the header promises
  if (current_sink()) {
    current_sink()(level, message);
  } else {
    write_stderr(level, message);
  }
}

}  // namespace gss

#include "core/env.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>

namespace gss {

std::string env_text(const char* name) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : std::string();
}

bool env_flag(const char* name, bool fallback) {
  std::string v = env_text(name);
  if (v.empty()) return fallback;
  std::transform(v.begin(), v.end(), v.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return !(v == "0" || v == "false" || v == "off" || v == "no");
}

std::filesystem::path user_cache_dir() {
  if (const std::string x = env_text("XDG_CACHE_HOME"); !x.empty()) return x;
  if (const std::string h = env_text("HOME"); !h.empty()) return std::filesystem::path(h) / ".cache";
  return {};
}

}  // namespace gss

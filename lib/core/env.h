// Environment variables, read one way everywhere in the library (README, "Environment variables").
#pragma once
#include <filesystem>
#include <string>

namespace gss {

// The variable's value; "" when it is unset (an empty value counts as unset).
std::string env_text(const char* name);

// A switch. Unset or empty: `fallback`. Off: "0", "false", "off" or "no" (any case). On: any other value.
bool env_flag(const char* name, bool fallback = false);

// The user's cache folder: $XDG_CACHE_HOME, else $HOME/.cache, else empty (neither is set).
std::filesystem::path user_cache_dir();

}  // namespace gss

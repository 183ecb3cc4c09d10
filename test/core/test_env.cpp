// The one reading of environment switches (core/env.h): its truth rule and the user cache folder.
#include <catch2/catch.hpp>

#include "core/env.h"
#include "support/scoped_env.h"

using namespace gss;

TEST_CASE("env_flag: unset, empty, 0, false, off and no are off and any other value is on", "[unit]") {
  const char* name = "GSS_TEST_ENV_FLAG";
  ::unsetenv(name);
  CHECK_FALSE(env_flag(name));
  CHECK(env_flag(name, true));  // unset: the fallback
  for (const char* off : {"0", "false", "FALSE", "off", "Off", "no"}) {
    const test::ScopedEnv e(name, off);
    CHECK_FALSE(env_flag(name));
    CHECK_FALSE(env_flag(name, true));
  }
  for (const char* on : {"1", "true", "on", "yes", "2", "anything"}) {
    const test::ScopedEnv e(name, on);
    CHECK(env_flag(name));
  }
  const test::ScopedEnv empty(name, "");
  CHECK_FALSE(env_flag(name));
  CHECK(env_flag(name, true));  // empty counts as unset
  CHECK(env_text(name).empty());
}

TEST_CASE("env_text and user_cache_dir: XDG_CACHE_HOME, else HOME/.cache, else none", "[unit]") {
  {
    const test::ScopedEnv x("XDG_CACHE_HOME", "/x/cache");
    CHECK(env_text("XDG_CACHE_HOME") == "/x/cache");
    CHECK(user_cache_dir() == std::filesystem::path("/x/cache"));
  }
  {
    const test::ScopedEnv x("XDG_CACHE_HOME", "");
    const test::ScopedEnv h("HOME", "/home/u");
    CHECK(user_cache_dir() == std::filesystem::path("/home/u/.cache"));
    const test::ScopedEnv no_home("HOME", "");
    CHECK(user_cache_dir().empty());
  }
}

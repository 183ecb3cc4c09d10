// The log sink (gsscale/log.h): the default writes to stderr as the library did before there was a sink;
// a sink set receives each message with its level; an empty one restores the default.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/log.h"
#include "gsscale/log.h"
#include "support/test_data.h"

namespace {

// What `body` writes to file descriptor 2.
template <typename F>
std::string stderr_of(F body) {
  const std::string path = (gss::test::scratch_dir("gss_log_stderr") / "err.txt").string();
  std::fflush(stderr);
  const int saved = ::dup(2);
  FILE* f = std::fopen(path.c_str(), "w");
  ::dup2(::fileno(f), 2);
  body();
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(f);
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("log: the default sink writes one stderr line per message, a set sink gets the level", "[unit]") {
  CHECK(stderr_of([] {
          gss::log(gss::LogLevel::warning, "3 image(s) ignored");
          gss::log(gss::LogLevel::error, "cannot write t.json");
          gss::log(gss::LogLevel::info, "plain");
        }) == "warning: 3 image(s) ignored\ngsscale: cannot write t.json\nplain\n");

  std::vector<std::pair<gss::LogLevel, std::string>> got;
  gss::set_log_sink([&](gss::LogLevel level, std::string_view m) { got.emplace_back(level, std::string(m)); });
  const std::string written = stderr_of([] { gss::log(gss::LogLevel::warning, "to the sink"); });
  gss::set_log_sink({});
  CHECK(written.empty());
  REQUIRE(got.size() == 1);
  CHECK(got[0].first == gss::LogLevel::warning);
  CHECK(got[0].second == "to the sink");
  CHECK(stderr_of([] { gss::log(gss::LogLevel::warning, "again"); }) == "warning: again\n");
}

// gss::recipe_schedule: the 30000-step recipe fitted to shorter runs (lib/train/schedule.cpp).
#include <catch2/catch.hpp>

#include <algorithm>

#include "gsscale/train_config.h"

namespace {

void check_schedule(const gss::Schedule& s, int start, int stop, int every, int reset, int sh) {
  CHECK(s.refine_start == start);
  CHECK(s.refine_stop == stop);
  CHECK(s.refine_every == every);
  CHECK(s.reset_every == reset);
  CHECK(s.sh_degree_interval == sh);
}

}  // namespace

TEST_CASE("schedule: the refine phase is fitted to the run, the time constants kept where they fit", "[unit]") {
  check_schedule(gss::recipe_schedule(30000), 500, 15000, 100, 3000, 1000);
  check_schedule(gss::recipe_schedule(60000), 500, 15000, 100, 3000, 1000);  // longer runs keep the recipe
  check_schedule(gss::recipe_schedule(15000), 500, 7500, 100, 3000, 1000);
  check_schedule(gss::recipe_schedule(7000), 500, 3500, 100, 2333, 1000);
  check_schedule(gss::recipe_schedule(3000), 500, 1500, 100, 1000, 500);
  // 1000 steps: the window 167..500 keeps the recipe's period of 100 (3 refines), and 300 steps the window
  // 50..150 one refine.
  check_schedule(gss::recipe_schedule(1000), 167, 500, 100, 333, 166);
  check_schedule(gss::recipe_schedule(300), 50, 150, 100, 100, 50);
  // Degenerate runs still give a schedule every rule can run on (no zero period).
  check_schedule(gss::recipe_schedule(1), 1, 1, 1, 1, 1);
  check_schedule(gss::recipe_schedule(0), 1, 1, 1, 1, 1);
  // Every scaled run still resets before it stops refining, so the too-big prune (after the first reset)
  // runs in it, and the SH degree reaches 3 well before the end.
  for (int n : {300, 1000, 2000, 3000, 7000, 15000}) {
    const gss::Schedule s = gss::recipe_schedule(n);
    INFO(n << " steps: " << gss::describe(s));
    CHECK(s.reset_every < s.refine_stop);
    CHECK((s.refine_stop - s.refine_start) / s.refine_every >= 1);  // at least one refine
    CHECK(s.refine_every == std::min(100, s.refine_stop - s.refine_start));
    CHECK(3 * s.sh_degree_interval < n);
  }
}

TEST_CASE("schedule: a config's schedule is set and read back, and described in one line", "[unit]") {
  gss::TrainConfig c;
  check_schedule(gss::schedule_of(c), 500, 15000, 100, 3000, 1000);  // TrainConfig holds the recipe
  gss::set_schedule(c, gss::recipe_schedule(1000));
  check_schedule(gss::schedule_of(c), 167, 500, 100, 333, 166);
  CHECK(c.densify.refine_start == 167);
  CHECK(c.sh_degree_interval == 166);
  CHECK(gss::describe(gss::schedule_of(c)) ==
        "refine every 100 from 167 to 500, opacity reset every 333 (too-big prune after the first), SH degree +1 "
        "every 166");
}

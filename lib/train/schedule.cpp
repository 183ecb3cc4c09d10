// The recipe's schedule fitted to the run length (gss::recipe_schedule, declared in gsscale/train_config.h).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gsscale/train_config.h"

namespace gss {

Schedule recipe_schedule(int iterations) {
  const Schedule recipe;
  if (iterations >= kRecipeIterations) return recipe;
  const double s = double(std::max(iterations, 0)) / kRecipeIterations;
  const auto scaled = [s](int steps) { return std::max(1, int(std::lround(steps * s))); };
  Schedule out;
  out.refine_start = scaled(recipe.refine_start);
  out.refine_stop = scaled(recipe.refine_stop);
  out.reset_every = scaled(recipe.reset_every);
  out.sh_degree_interval = scaled(recipe.sh_degree_interval);
  out.refine_every = std::clamp((out.refine_stop - out.refine_start) / 10, 1, recipe.refine_every);
  return out;
}

Schedule schedule_of(const TrainConfig& c) {
  return Schedule{c.densify.refine_start, c.densify.refine_stop, c.densify.refine_every, c.densify.reset_every,
                  c.sh_degree_interval};
}

void set_schedule(TrainConfig& c, const Schedule& s) {
  c.densify.refine_start = s.refine_start;
  c.densify.refine_stop = s.refine_stop;
  c.densify.refine_every = s.refine_every;
  c.densify.reset_every = s.reset_every;
  c.sh_degree_interval = s.sh_degree_interval;
}

std::string describe(const Schedule& s) {
  char line[200];
  std::snprintf(line, sizeof line,
                "refine every %d from %d to %d, opacity reset every %d (too-big prune after the first), SH degree +1 "
                "every %d",
                s.refine_every, s.refine_start, s.refine_stop, s.reset_every, s.sh_degree_interval);
  return line;
}

}  // namespace gss

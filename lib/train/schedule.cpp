// The recipe's schedule fitted to the run length (gss::recipe_schedule, declared in gsscale/train_config.h).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gsscale/train_config.h"

namespace gss {

Schedule recipe_schedule(int iterations) {
  const Schedule recipe;
  if (iterations >= kRecipeIterations) return recipe;
  const int n = std::max(iterations, 0);
  Schedule out;
  // The phase: refinement for the first half of the run.
  out.refine_stop = std::max(1, int(std::lround(double(recipe.refine_stop) * n / kRecipeIterations)));
  // The time constants, shortened only where the run has no room for them.
  out.refine_start = std::max(1, std::min(recipe.refine_start, int(std::lround(out.refine_stop / 3.0))));
  // The refine period stays the recipe's 100 steps (at most the window, so one refine always runs): its
  // statistic needs that many steps to mean something. Cutting the window in 10 instead (a refine every
  // 10 steps in a 300-step run) made the model explode: 10.6 dB where a refine every 100 gives 16.2
  // (docs/quality.md, "Short runs").
  out.refine_every = std::clamp(out.refine_stop - out.refine_start, 1, recipe.refine_every);
  out.reset_every = std::max(1, std::min(recipe.reset_every, int(std::lround(out.refine_stop * 2 / 3.0))));
  out.sh_degree_interval = std::max(1, std::min(recipe.sh_degree_interval, n / 6));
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

// gss::app::train_cells (train_cells.h): partition, train this rank's cells, merge on rank 0. Each phase
// ends in a gather of every rank's status, so a rank that fails never leaves the others waiting, and
// every rank exits with the same status.
#include "train_cells.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <gsscale/dataset.h>
#include <gsscale/errors.h>
#include <gsscale/evaluate.h>
#include <gsscale/ply.h>

#include "app_common.h"

namespace gss::app {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kInterrupted = 130;

// The partition every rank computes from the same capture (so the same cells), and the views' names.
struct Plan {
  ScenePartition partition;
  std::vector<std::string> names;  // per dataset view
  std::vector<std::string> test_names;
};

// The process's peak resident memory so far (getrusage: Linux reports KiB).
int64_t peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return int64_t(u.ru_maxrss) * 1024;
}

// Writes `j` to `path` through a temp file renamed into place (nothing half-written).
void write_json(const fs::path& path, const json& j) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << j.dump(2) << "\n";
    if (!out) throw Error("cannot write " + tmp.string());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw Error("cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message());
}

json read_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read " + path.string());
  return json::parse(in);
}

// A number or null (JSON has no infinity: the outer sides of the outer cores).
json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// FNV-1a over what makes a cell's training: its views, its points and the run's length and seed. A
// finished cell whose cell.json holds another value is trained again.
std::string cell_inputs(const PartitionCell& cell, const std::vector<std::string>& names, const TrainConfig& config) {
  uint64_t h = 0xcbf29ce484222325ull;
  const auto eat = [&](const void* data, size_t n) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  };
  for (size_t v : cell.views) eat(names[v].data(), names[v].size() + 1);
  eat(cell.points.data(), cell.points.size() * sizeof(uint32_t));
  const int64_t run[3] = {config.iterations, int64_t(config.seed), config.sh_degree};
  eat(run, sizeof run);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

fs::path cell_dir(const TrainConfig& config, size_t c) { return fs::path(config.out_dir) / "cells" / std::to_string(c); }

// The plan needs the cameras and the points, not the pixels, so no image is decoded, except on the rank
// that makes the reduced copies of a --downscale run (rank 0, before the others start: one writer per file).
Plan make_plan(const TrainConfig& config, const PartitionOptions& options, bool make_reduced_copies) {
  DatasetOptions dopt = dataset_options(config);
  dopt.decode_images = make_reduced_copies && config.downscale > 1;
  dopt.cache_bytes = std::min<size_t>(dopt.cache_bytes, size_t(64) << 20);
  const Dataset data = Dataset::open(config.data_dir, dopt);
  Plan plan;
  if (data.points().size() == 0)
    throw InputError(config.data_dir + ": --partition needs the capture's points (SfM or ply_file_path) to cut it "
                                       "into cells; this capture has none");
  plan.partition = partition_scene(data, options);
  for (size_t i = 0; i < data.size(); ++i) plan.names.push_back(data.view(i).name);
  for (size_t i : data.test_views()) plan.test_names.push_back(data.view(i).name);
  return plan;
}

// How many cells a training view trains, on average: 1 when the cells share no view, the cell count when
// every view is in every cell.
double cells_per_training_view(const Plan& plan) {
  size_t assigned = 0;
  for (const PartitionCell& c : plan.partition.cells) assigned += c.views.size();
  const size_t train = plan.names.size() - plan.test_names.size();
  return train > 0 ? double(assigned) / double(train) : 0.0;
}

void write_partition(const fs::path& path, const Plan& plan, const PartitionOptions& options) {
  const ScenePartition& p = plan.partition;
  json cells = json::array();
  for (size_t c = 0; c < p.cells.size(); ++c) {
    const PartitionCell& cell = p.cells[c];
    json views = json::array();
    for (size_t v : cell.views) views.push_back(plan.names[v]);
    cells.push_back({{"cell", c},
                     {"core_lo", {finite_or_null(cell.core_lo[0]), finite_or_null(cell.core_lo[1])}},
                     {"core_hi", {finite_or_null(cell.core_hi[0]), finite_or_null(cell.core_hi[1])}},
                     {"margin_lo", {cell.margin_lo[0], cell.margin_lo[1]}},
                     {"margin_hi", {cell.margin_hi[0], cell.margin_hi[1]}},
                     {"core_points", cell.core_points.size()},
                     {"points", cell.points.size()},
                     {"views", views}});
  }
  write_json(path, {{"cells", cells},
                    {"margin", options.margin},
                    {"visibility", options.visibility},
                    {"cells_per_training_view", cells_per_training_view(plan)},
                    {"origin", p.origin},
                    {"axis_u", p.axis_u},
                    {"axis_v", p.axis_v},
                    {"scene_scale", p.scene_scale}});
}

// What one rank did with its cells: the exit status and, on failure, the cell that failed.
struct RankStatus {
  int code = 0;
  int64_t failed_cell = -1;
};

// Trains cell c under OUT/cells/<c>/ and writes its core Gaussians (core.ply), then cell.json.
// Returns false when interrupted (its checkpoint is written).
bool train_cell(Context& ctx, const TrainConfig& config, const CellRunOptions& options, const Plan& plan, size_t c,
                const MpiWorld& world) {
  const PartitionCell& cell = plan.partition.cells[c];
  const fs::path dir = cell_dir(config, c);
  const std::string inputs = cell_inputs(cell, plan.names, config);
  const std::string label = "cell " + std::to_string(c) + " of " + std::to_string(plan.partition.cells.size()) +
                            (world.size() > 1 ? " (rank " + std::to_string(world.rank()) + ")" : "");
  if (options.resume && fs::exists(dir / "core.ply") && fs::exists(dir / "cell.json") &&
      read_json(dir / "cell.json").value("inputs", "") == inputs) {
    std::fprintf(stderr, "gsscale-train: %s: finished earlier, kept (%s)\n", label.c_str(), (dir / "core.ply").c_str());
    return true;
  }
  TrainConfig cc = config;
  cc.out_dir = dir.string();
  cc.view_subset.clear();
  for (size_t v : cell.views) cc.view_subset.push_back(plan.names[v]);
  cc.point_subset = cell.points;
  cc.scene_scale = plan.partition.scene_scale;
  if (!config.timeline_path.empty()) cc.timeline_path = (dir / "timeline.json").string();
  Trainer trainer(ctx, cc, options.resume);
  std::fprintf(stderr, "gsscale-train: %s: %zu training views, %zu initial points (%zu in the core)%s\n", label.c_str(),
               cell.views.size(), cell.points.size(), cell.core_points.size(),
               trainer.resumed() ? (", resumed at step " + std::to_string(trainer.step_count())).c_str() : "");
  if (options.train(trainer, label) == TrainOutcome::interrupted) return false;
  const GaussianSet trained = trainer.gaussians();
  const GaussianSet core = core_gaussians(plan.partition, c, trained);
  write_ply((dir / "core.ply").string(), core);
  // The cell's own metrics.json (no test views) holds its training time, resumed sessions included.
  const double train_s = read_json(dir / "metrics.json").value("wall_s", 0.0);
  write_json(dir / "cell.json", {{"cell", c},
                                 {"rank", world.rank()},
                                 {"inputs", inputs},
                                 {"views", cell.views.size()},
                                 {"initial_points", cell.points.size()},
                                 {"core_points", cell.core_points.size()},
                                 {"gaussians_trained", trained.size()},
                                 {"gaussians_kept", core.size()},
                                 {"steps", trainer.step_count()},
                                 {"train_s", train_s},
                                 {"rank_peak_rss_bytes", peak_rss_bytes()}});
  std::fprintf(stderr, "gsscale-train: %s: kept %zu of %zu Gaussians (their means in the core), %.1f s\n",
               label.c_str(), core.size(), trained.size(), train_s);
  return true;
}

// Rank 0: the cells' core Gaussians in cell order -> OUT/point_cloud.ply, evaluated on the held-out views.
void merge_and_evaluate(Context& ctx, const TrainConfig& config, const CellRunOptions& options, const Plan& plan,
                        const std::vector<int64_t>& rank_rss, double wall_s) {
  const size_t n = plan.partition.cells.size();
  GaussianSet merged;
  merged.sh_degree = config.sh_degree;
  json cells = json::array();
  for (size_t c = 0; c < n; ++c) {
    append_gaussians(merged, read_ply((cell_dir(config, c) / "core.ply").string()));
    json figures = read_json(cell_dir(config, c) / "cell.json");
    figures.erase("inputs");
    cells.push_back(std::move(figures));
  }
  const fs::path out(config.out_dir);
  write_ply((out / "point_cloud.ply").string(), merged);

  DatasetOptions dopt = dataset_options(config);
  dopt.view_subset = plan.test_names;  // only the held-out views are decoded (all of them when there are none)
  const Dataset data = Dataset::open(config.data_dir, dopt);
  EvalOptions eval;
  eval.background = config.background;
  eval.sh_degree = config.sh_degree;
  if (config.save_eval_images) eval.comparison_dir = (out / "eval").string();
  eval.lpips = config.eval_lpips;
  eval.lpips_weights = config.lpips_weights;
  EvalResult r = data.test_views().empty() ? EvalResult{} : evaluate_model(ctx, data, merged, eval);
  r.gaussians = uint32_t(merged.size());
  r.step = config.iterations;
  write_metrics((out / "metrics.json").string(), ctx, r, wall_s);
  json metrics = read_json(out / "metrics.json");
  json ranks = json::array();
  for (size_t k = 0; k < rank_rss.size(); ++k) ranks.push_back({{"rank", k}, {"peak_rss_bytes", rank_rss[k]}});
  metrics["partition"] = {{"cells", cells},
                          {"ranks", ranks},
                          {"margin", options.partition.margin},
                          {"visibility", options.partition.visibility},
                          {"cells_per_training_view", cells_per_training_view(plan)},
                          {"merge_peak_rss_bytes", peak_rss_bytes()}};
  write_json(out / "metrics.json", metrics);
  if (options.on_merged) options.on_merged(r);
}

// Runs `body`, turning an exception into an exit status and its message (in the flags' terms).
template <typename F>
int guarded(std::string& message, F&& body) {
  try {
    body();
    return 0;
  } catch (const InputError& e) {
    message = in_flag_terms(e.what());
    return 2;
  } catch (const std::exception& e) {
    message = in_flag_terms(e.what());
    return 1;
  }
}

// The first non-zero status of any rank (interruptions give way to failures).
int worst(const std::vector<int64_t>& codes) {
  int out = 0;
  for (int64_t c : codes)
    if (c != 0 && (out == 0 || out == kInterrupted)) out = int(c);
  return out;
}

}  // namespace

int train_cells(Context& ctx, const TrainConfig& config, const CellRunOptions& options, MpiWorld& world) {
  const auto start = std::chrono::steady_clock::now();
  // Phase 1: every rank partitions the same capture (rank 0 first: it makes any reduced images).
  Plan plan;
  int code = 0;
  std::string message;
  const auto plan_here = [&] {
    code = guarded(message, [&] {
      plan = make_plan(config, options.partition, world.rank() == 0);
      if (world.rank() == 0) {
        fs::create_directories(fs::path(config.out_dir) / "cells");
        write_partition(fs::path(config.out_dir) / "partition.json", plan, options.partition);
      }
    });
  };
  if (world.rank() == 0) plan_here();
  world.barrier();
  if (world.rank() != 0) plan_here();
  {
    const std::vector<int64_t> codes = world.all_gather(code);
    const std::vector<std::string> messages = world.all_gather(message);
    if (const int bad = worst(codes)) {  // rank 0 says why (every rank read the same capture)
      if (world.rank() == 0) {
        size_t k = 0;
        while (codes[k] == 0) ++k;
        std::fprintf(stderr, "gsscale-train: error: %s%s\n",
                     k > 0 ? ("rank " + std::to_string(k) + ": ").c_str() : "", messages[k].c_str());
      }
      return bad;
    }
  }
  const size_t n = plan.partition.cells.size();
  if (world.rank() == 0) {
    std::fprintf(stderr, "gsscale-train: %zu cells on %d rank%s (scene scale %.3f, margin %g, visibility %g); "
                 "views per cell:", n, world.size(), world.size() > 1 ? "s" : "", plan.partition.scene_scale,
                 double(options.partition.margin), double(options.partition.visibility));
    for (const PartitionCell& c : plan.partition.cells) std::fprintf(stderr, " %zu", c.views.size());
    const double overlap = cells_per_training_view(plan);
    std::fprintf(stderr, " (a training view trains %.2f cells on average)\n", overlap);
    // Each cell's steps train only its own Gaussians, so a view shared by k cells costs k steps where one
    // process spends one (docs/scale-out.md, "Why the same total steps cost").
    if (n > 1 && overlap >= 0.75 * double(n))
      std::fprintf(stderr, "gsscale-train: warning: most training views see most cells, so the cells barely split "
                   "the work: at the same total steps the merged model gets about 1/%.1f of one process's updates "
                   "per Gaussian; fewer cells, or a capture whose views each see a smaller part of it, suit "
                   "--partition better\n", overlap);
    if (size_t(world.size()) > n)
      std::fprintf(stderr, "gsscale-train: %d ranks for %zu cells: ranks %zu and up have nothing to train\n",
                   world.size(), n, n);
  }

  // Phase 2: this rank's cells, r, r + size, ...
  RankStatus status;
  for (size_t c = size_t(world.rank()); c < n && status.code == 0; c += size_t(world.size())) {
    bool finished = true;
    status.code = guarded(message, [&] { finished = train_cell(ctx, config, options, plan, c, world); });
    if (status.code == 0 && !finished) status.code = kInterrupted;
    if (status.code != 0) status.failed_cell = int64_t(c);
  }
  const std::vector<int64_t> codes = world.all_gather(status.code);
  const std::vector<int64_t> failed = world.all_gather(status.failed_cell);
  const std::vector<int64_t> rss = world.all_gather(peak_rss_bytes());
  const std::vector<std::string> messages = world.all_gather(message);
  if (const int bad = worst(codes)) {
    if (world.rank() == 0) {
      for (size_t k = 0; k < codes.size(); ++k) {
        if (codes[k] == 0) continue;
        const std::string where = world.size() > 1 ? " on rank " + std::to_string(k) : "";
        if (codes[k] == kInterrupted)
          std::fprintf(stderr, "gsscale-train: cell %lld%s was interrupted; its checkpoint is in %s\n",
                       static_cast<long long>(failed[k]), where.c_str(), cell_dir(config, size_t(failed[k])).c_str());
        else
          std::fprintf(stderr, "gsscale-train: error: cell %lld%s: %s\n", static_cast<long long>(failed[k]),
                       where.c_str(), messages[k].c_str());
      }
      std::fprintf(stderr, "gsscale-train: nothing merged (%s/point_cloud.ply not written); --resume trains the "
                   "unfinished cells on and keeps the finished ones\n", config.out_dir.c_str());
    }
    return bad;
  }

  // Phase 3: rank 0 merges and evaluates; every rank exits with its status.
  if (world.rank() == 0) {
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    code = guarded(message, [&] { merge_and_evaluate(ctx, config, options, plan, rss, wall_s); });
    if (code != 0) std::fprintf(stderr, "gsscale-train: error: merge: %s\n", message.c_str());
  }
  return int(world.all_gather(code)[0]);
}

}  // namespace gss::app

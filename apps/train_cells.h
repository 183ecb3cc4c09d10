// gsscale-train --partition N (docs/scale-out.md): the scene cut into N cells (gss::partition_scene), each
// trained by the full trainer on its own views and points under OUT/cells/<c>/, rank r of an MPI job
// taking cells r, r + size, ... (all of them in one process without mpirun); then rank 0 keeps each
// cell's Gaussians in its core, concatenates them in cell order into OUT/point_cloud.ply, and evaluates
// that on the held-out views (OUT/metrics.json with a "partition" block of per-cell figures).
#pragma once
#include <functional>
#include <string>

#include <gsscale/context.h>
#include <gsscale/partition.h>
#include <gsscale/train_config.h>
#include <gsscale/train_stats.h>
#include <gsscale/trainer.h>

#include "mpi_world.h"

namespace gss::app {

struct CellRunOptions {
  PartitionOptions partition;
  bool resume = false;  // continue each unfinished cell from its checkpoint; finished cells are skipped
  // Runs one cell's trainer to its end (the app's progress and Ctrl-C handling); `label` names the cell.
  std::function<TrainOutcome(Trainer& trainer, const std::string& label)> train;
  // Rank 0, after the merge: the merged model's evaluation, for the one-line report.
  std::function<void(const EvalResult& result)> on_merged;
};

// The whole partitioned run on this rank; every rank returns the same exit status: 0, 1 (a failure), 2
// (bad input) or 130 (interrupted; --resume continues). A failing cell prints one line naming the rank
// and the cell; rank 0 then says which cells failed and that nothing was merged.
int train_cells(Context& ctx, const TrainConfig& config, const CellRunOptions& options, MpiWorld& world);

}  // namespace gss::app

// The public gss::Trainer (gsscale/trainer.h): a handle that forwards to Trainer::Impl (train/trainer.h).
#include "gsscale/trainer.h"

#include "train/trainer.h"

namespace gss {

Trainer::Trainer(Context& ctx, TrainConfig config, bool resume)
    : impl_(std::make_unique<Impl>(ctx, std::move(config), resume)) {}
Trainer::~Trainer() = default;

const TrainConfig& Trainer::config() const { return impl_->config(); }
const Dataset& Trainer::dataset() const { return impl_->dataset(); }
int Trainer::step_count() const { return impl_->step_count(); }
float Trainer::scene_scale() const { return impl_->scene_scale(); }
uint32_t Trainer::gaussian_count() const { return impl_->gaussian_count(); }
bool Trainer::resumed() const { return impl_->resumed(); }

TrainOutcome Trainer::train(const TrainCallbacks& callbacks) { return impl_->train(callbacks); }
StepStats Trainer::step() { return impl_->step(); }
EvalResult Trainer::evaluate() { return impl_->evaluate(); }
GaussianSet Trainer::gaussians() { return impl_->gaussians(); }
void Trainer::save_ply(const std::string& path) { impl_->save_ply(path); }
void Trainer::save_checkpoint() { impl_->save_checkpoint(); }
void Trainer::write_metrics(const EvalResult& result, double wall_seconds) const {
  impl_->write_metrics(result, wall_seconds);
}

}  // namespace gss

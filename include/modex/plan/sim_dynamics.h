// SIM+CEM's dynamics: MuJoCo itself, one SimHand (own mjData) per worker
// thread, every rollout starting from the full simulator state set by setStart.
#pragma once
#include "modex/core/sim_hand.h"
#include "modex/plan/planner.h"

namespace modex::plan {

class SimDynamics : public Dynamics {
 public:
  SimDynamics(std::shared_ptr<const SimModel> model, Setting setting, int threads = 2);
  int stateDim() const override { return model_->description().state_dim; }
  int actionDim() const override { return model_->description().action_dim; }
  // The rollouts start from this hand's full state (joints, velocities, activations),
  // not from the fingertip vector passed to rollout().
  void setStart(const SimHand& hand);
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) override;

 private:
  std::shared_ptr<const SimModel> model_;
  Setting setting_;
  std::vector<std::unique_ptr<SimHand>> workers_;
  std::unique_ptr<SimHand> start_;
};

}  // namespace modex::plan

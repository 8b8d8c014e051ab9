// One planner for the reach task, whichever method: it owns the models, the
// optimiser and (for sim_cem) the simulator dynamics, and runs MPC.
// The CLI, the evaluation and planner_node all plan through this class.
#pragma once
#include <atomic>
#include <functional>

#include "modex/plan/planner.h"
#include "modex/plan/sim_dynamics.h"

namespace modex::plan {

// What MPC acts on: a simulated hand in-process, or a hand node through ROS.
class HandEnvironment {
 public:
  virtual ~HandEnvironment() = default;
  virtual torch::Tensor observe() = 0;                   // fingertips [S], metres
  virtual void apply(const torch::Tensor& action) = 0;   // one control step of the setting
  virtual const SimHand* simulator() const { return nullptr; }  // for sim_cem
};

class SimEnvironment : public HandEnvironment {
 public:
  SimEnvironment(SimHand* hand, Setting setting) : hand_(hand), setting_(setting) {}
  torch::Tensor observe() override;
  void apply(const torch::Tensor& action) override;
  const SimHand* simulator() const override { return hand_; }

 private:
  SimHand* hand_;
  Setting setting_;
};

struct MpcConfig {
  int max_steps = 1;
  double success_threshold_m = 0.015;
};

struct MpcResult {
  bool success = false;
  bool stopped = false;          // stop() was called
  int steps = 0;
  double final_error_m = 0;      // mean fingertip distance to the target
  double final_authors_error_m = 0;
  std::vector<double> error_m;          // mean fingertip distance before the first step and after each
  std::vector<double> authors_error_m;  // the same states' authors' error
  std::vector<double> step_ms;   // planning time per step
  long samples_per_step = 0;
};

struct ModelSet {
  std::shared_ptr<learn::InternalModel> forward, inverse;
  std::shared_ptr<const SimModel> simulator;  // sim_cem
};

class ReachPlanner {
 public:
  // Throws modex::Error if the method lacks what it needs (a forward model, an
  // inverse model for modex, a simulator for sim_cem) or the models do not fit the hand.
  ReachPlanner(const HandDescription& hand, Setting setting, Method method, const PlannerConfig& config,
               const ModelSet& models);

  PlanResult plan(const torch::Tensor& state, const torch::Tensor& target, const SimHand* simulator = nullptr);
  // After each executed step: the state, the action and the next state. Called
  // between two planning steps, so replaceModels may be called from it.
  using StepCallback = std::function<void(const torch::Tensor& state, const torch::Tensor& action,
                                          const torch::Tensor& next_state)>;
  MpcResult reach(HandEnvironment& env, const torch::Tensor& target, const MpcConfig& mpc,
                  const std::atomic<bool>* stop = nullptr,
                  const std::function<void(const PlanResult&)>& on_plan = nullptr,
                  const StepCallback& on_step = nullptr);
  // Plans with other models of the same hand and setting from the next step on
  // (online adaptation); the optimiser keeps its warm start. Checked as in the constructor.
  void replaceModels(const ModelSet& models);
  // Warm start by hand, for MPC loops other than reach(): `steps` control steps have
  // passed since the last plan (each shifts the kept solution by one), or start afresh.
  void shiftWarmStart(int steps);
  void resetWarmStart();
  void reseed(std::uint64_t seed);  // the optimiser's random stream
  Method method() const { return method_; }
  const PlannerConfig& config() const { return config_; }
  Dynamics& dynamics() { return *dynamics_; }

 private:
  HandDescription hand_;
  Setting setting_;
  Method method_;
  PlannerConfig config_;
  ModelSet models_;
  std::unique_ptr<Dynamics> dynamics_;
  SimDynamics* sim_ = nullptr;
  std::unique_ptr<Optimizer> optimizer_;
};

// Checks a target: the hand's state length, finite. Throws modex::Error naming the problem.
torch::Tensor checkedTarget(const std::vector<double>& target, const HandDescription& hand);

}  // namespace modex::plan

// The fingertip reach task (the reach study's, issue 17) as an RL environment.
//
// Goal-conditioned: observation = [fingertips, target fingertips], each
// z-scored with the exploration data's per-dimension mean and deviation (the
// same normaliser for both halves, so the policy sees the target in the
// frame of the state). Action = the hand's normalised action, held for one
// control step of the setting. Reward = -100 x the mean fingertip distance in
// metres (minus the distance in cm: the reach study's error, no shaping
// besides the scale). An episode ends, terminal, when that distance is under
// the hand's success threshold (the MPC's stopping rule), and is truncated
// after max_steps (the reach study's 30 sequential steps). Episodes start as
// the reach study's (plan::startEpisode).
#pragma once
#include <Eigen/Core>
#include <functional>
#include <memory>
#include <random>

#include "modex/core/dataset.h"
#include "modex/core/sim_hand.h"
#include "modex/plan/reach_eval.h"
#include "modex/rl/env.h"

namespace modex::rl {

struct ReachTaskConfig {
  int max_steps = 30;
  double reward_scale = 100;  // reward = -scale * mean fingertip distance (m)
};

// z-scores of the fingertips, from exploration data.
struct ObservationNormaliser {
  std::vector<float> mean, std;
  static ObservationNormaliser fromData(const TransitionSet& data);
};

class ReachTask : public RlEnv {
 public:
  // `targets`: the pool reset() draws from (next states of exploration data).
  ReachTask(std::shared_ptr<const SimModel> sim, Setting setting, std::vector<Eigen::VectorXf> targets,
            ObservationNormaliser normaliser, ReachTaskConfig config = {});
  int observationDim() const override { return 2 * state_dim_; }
  int actionDim() const override { return hand_.actionDim(); }
  std::vector<float> reset(std::uint64_t seed) override;        // target drawn from the pool with the seed
  std::vector<float> reset(std::uint64_t seed, const Eigen::VectorXf& target);  // a given target
  EnvStep step(const std::vector<float>& action) override;
  double error() const { return error_; }  // the current mean fingertip distance, m
  bool solved() const { return error_ < threshold_; }
  SimHand& hand() { return hand_; }
  const ReachTaskConfig& config() const { return config_; }
  const ObservationNormaliser& normaliser() const { return norm_; }

 private:
  std::vector<float> observation() const;
  void measure();
  SimHand hand_;
  Setting setting_;
  std::vector<Eigen::VectorXf> pool_;
  ObservationNormaliser norm_;
  ReachTaskConfig config_;
  int state_dim_;
  double threshold_;
  Eigen::VectorXf target_;
  Eigen::VectorXd tips_;
  double error_ = 0;
  int steps_ = 0;
  bool done_ = true;
};

std::vector<Eigen::VectorXf> targetPool(const TransitionSet& data);  // every next state

// The reach study's evaluation for a policy: the same targets, episode seeds
// (seed * 100003 + e), start, step limit and success rule as
// plan::evaluateReach, so the rows compare with the model-based ones.
// `policy` maps an observation to an action of the task.
using PolicyFn = std::function<std::vector<float>(const std::vector<float>& observation)>;
plan::ReachSummary evaluateReachPolicy(ReachTask& task, const PolicyFn& policy,
                                       const std::vector<torch::Tensor>& targets, int episodes, std::uint64_t seed);

}  // namespace modex::rl

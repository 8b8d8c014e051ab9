// In-hand reorientation (InHandEnv) as an RL environment, for SAC's in-hand curve
// (the paper's Fig. 5 includes it; the authors' SAC: 4_inhand_mani_rl.py).
//
// Observation (24, the authors' layout: fingertips, object position and axis,
// goal axis): positions relative to the position goal (eps_ball) and scaled by
// 1 / 0.05 m, so that they are of order one like the axes; the object's unit
// axis; the goal's unit axis. Action: the 39 muscles. Reward: the paper's
// (-|dpos| + cos - 5 dropped) each step. A drop ends the episode as a terminal
// state; step 50 truncates it. Success: solved at some step (the study's rule).
#pragma once
#include <memory>
#include <string>

#include "modex/core/inhand.h"
#include "modex/rl/env.h"

namespace modex::rl {

constexpr int kInHandObservationDim = kInHandStateDim + 3;

class InHandRlTask : public RlEnv {
 public:
  explicit InHandRlTask(const std::string& task, InHandOptions options = {});
  int observationDim() const override { return kInHandObservationDim; }
  int actionDim() const override { return env_.actionDim(); }
  std::vector<float> reset(std::uint64_t seed) override;
  EnvStep step(const std::vector<float>& action) override;
  InHandEnv& env() { return env_; }
  bool solvedSoFar() const { return solved_; }

 private:
  std::vector<float> observation() const;
  InHandEnv env_;
  bool solved_ = false;
};

struct InHandPolicyEvaluation {
  int episodes = 0;
  double success_rate = 0;  // fraction solved at some step
  double task_reward = 0;   // mean episode sum of the reward
  double drop_rate = 0, final_cos = 0;
};
using InHandPolicyFn = std::function<std::vector<float>(const std::vector<float>&)>;
// `episodes` episodes seeded seed, seed + 1, ...
InHandPolicyEvaluation evaluateInHandPolicy(InHandRlTask& task, const InHandPolicyFn& policy, int episodes,
                                            std::uint64_t seed);

}  // namespace modex::rl

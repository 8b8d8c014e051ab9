// A trained policy as a self-describing file (the models' container, CRC-
// checked): what it acts on, how its observation is built, its action map
// (SAR's synergies), how and on what it was trained, then the actor's weights.
#pragma once
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"
#include "modex/rl/sac.h"

namespace modex::rl {

// SAR's action: the agent outputs [synergy activations (k), direct action (A)];
// the hand gets clip(phi * (W s + c) + (1 - phi) * direct, -1, 1), W s + c being
// the synergies' decoding (PCA, ICA and scaling composed, so affine).
struct SynergyMap {
  int count = 0;               // k; 0: no synergies (SAC)
  double phi = 0.66;           // SAR's blend of the synergy and the direct action
  Eigen::MatrixXf decode;      // A x k
  Eigen::VectorXf offset;      // A
  std::vector<double> explained_variance;  // of the PCA components kept, cumulative fraction
  int agentActionDim(int hand_action_dim) const { return count ? count + hand_action_dim : hand_action_dim; }
  std::vector<float> handAction(const std::vector<float>& agent_action, int hand_action_dim) const;
  nlohmann::json toJson() const;
  static SynergyMap fromJson(const nlohmann::json& j, const std::string& where);
};

struct PolicyInfo {
  std::string method;  // "sac" | "sar"
  std::string hand;
  Setting setting = Setting::kSequential;
  int state_dim = 0, action_dim = 0;  // the hand's
  std::vector<float> obs_mean, obs_std;  // the fingertips' z-scores (both halves of the observation)
  SacConfig sac;
  SynergyMap synergies;
  nlohmann::json task;        // the task's definition (reward, step limit, success rule)
  nlohmann::json training;    // steps, episodes, time, the final evaluation
  nlohmann::json provenance;  // data and seeds
};

class Policy {
 public:
  Policy(PolicyInfo info, SquashedGaussianActor actor);
  const PolicyInfo& info() const { return info_; }
  // Deterministic action for a hand state and a target (metres, the hand frame); checked.
  std::vector<float> act(const Eigen::VectorXf& fingertips, const Eigen::VectorXf& target);
  // Deterministic hand action for an already built observation.
  std::vector<float> actObservation(const std::vector<float>& observation);
  // Refused naming the mismatch: another hand, dims or setting (the task's step length).
  void checkFor(const HandDescription& hand, Setting setting, const std::string& where) const;

 private:
  PolicyInfo info_;
  SquashedGaussianActor actor_;
};

void savePolicy(const std::string& path, const PolicyInfo& info, SquashedGaussianActor& actor);
// Refused naming the problem: missing, truncated, corrupt, not a policy, weights that do not fit.
Policy loadPolicy(const std::string& path);

}  // namespace modex::rl

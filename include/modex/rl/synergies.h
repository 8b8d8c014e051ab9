// SAR's synergies (Berg, Caggiano and Kumar 2023): from actions recorded on a
// play phase, PCA to k components, FastICA on those, then each independent
// component scaled to [-1, 1] (sklearn's PCA -> FastICA -> MinMaxScaler((-1, 1))
// of the SAR tutorial). Every stage is affine, so the decoding from a synergy
// activation in [-1, 1]^k to an action is one affine map (SynergyMap).
// Eigen's symmetric eigensolver does the decompositions.
#pragma once
#include <Eigen/Core>
#include <cstdint>

#include "modex/rl/env.h"
#include "modex/rl/policy_file.h"

namespace modex::rl {

struct SynergyConfig {
  int count = 0;                  // k; 0: the fewest components explaining `variance`
  double variance = 0.8;          // of the actions, when count is 0
  double phi = 0.66;              // the SAR tutorial's blend
  int ica_iterations = 2000;      // sklearn's FastICA max_iter used by SAR
  double ica_tolerance = 1e-2;    // and its tol
  std::uint64_t seed = 0;
};

// `actions`: N x A, one recorded action per row. Throws modex::Error when there
// are too few rows, a non-finite value or no variance.
SynergyMap extractSynergies(const Eigen::MatrixXf& actions, const SynergyConfig& config);

// The synergy activations of actions (the inverse of the decoding, for tests and plots): N x k.
Eigen::MatrixXf synergyActivations(const SynergyMap& map, const Eigen::MatrixXf& actions);

}  // namespace modex::rl

namespace modex::rl {

// A task acted on through synergies: the agent's action is [k synergy
// activations, the inner task's action], mapped by SynergyMap::handAction.
class SynergyTask : public RlEnv {
 public:
  SynergyTask(RlEnv& inner, SynergyMap map) : inner_(inner), map_(std::move(map)) {}
  int observationDim() const override { return inner_.observationDim(); }
  int actionDim() const override { return map_.agentActionDim(inner_.actionDim()); }
  std::vector<float> reset(std::uint64_t seed) override { return inner_.reset(seed); }
  EnvStep step(const std::vector<float>& action) override {
    return inner_.step(map_.handAction(action, inner_.actionDim()));
  }
  const SynergyMap& map() const { return map_; }

 private:
  RlEnv& inner_;
  SynergyMap map_;
};

}  // namespace modex::rl

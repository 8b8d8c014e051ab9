// How a normalised action value becomes an actuator control: the one place
// for the map, shared by the hand simulation and the in-hand environment.
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>

#include "modex/core/hand_description.h"

namespace modex {

// a is clipped to [-1, 1] first. lo/hi: the actuator's ctrlrange.
inline double actionToControl(ActionMap map, double a, double lo, double hi) {
  a = std::clamp(a, -1.0, 1.0);
  if (map == ActionMap::kMyosuiteSigmoid) return 1.0 / (1.0 + std::exp(-5.0 * (a - 0.5)));
  return lo + 0.5 * (a + 1.0) * (hi - lo);
}

// A normalised action for `hand`: refused (false, the reason naming the hand or the
// actuator) unless it has action_dim finite values; shared by SimHand and InHandSim.
inline bool checkHandAction(const Eigen::VectorXd& action, const HandDescription& hand, std::string* reason) {
  if (action.size() != hand.action_dim) {
    if (reason) {
      *reason = "action has " + std::to_string(action.size()) + " values, hand '" + hand.name + "' expects " +
                std::to_string(hand.action_dim);
    }
    return false;
  }
  for (int i = 0; i < action.size(); ++i) {
    if (!std::isfinite(action[i])) {
      if (reason) *reason = "action[" + std::to_string(i) + "] (" + hand.actuators[i] + ") is not finite";
      return false;
    }
  }
  return true;
}

}  // namespace modex

// What a model-free agent sees of a task: observations, actions in [-1, 1]^A,
// rewards, and the end of an episode. ROS-free.
#pragma once
#include <cstdint>
#include <vector>

namespace modex::rl {

struct EnvStep {
  std::vector<float> observation;
  float reward = 0;
  bool terminal = false;   // ended in a state with no future (success): no bootstrap
  bool truncated = false;  // the time limit: the value is bootstrapped
  bool success = false;
  double error = 0;        // the task's own measure (reach: mean fingertip distance, m)
};

class RlEnv {
 public:
  virtual ~RlEnv() = default;
  virtual int observationDim() const = 0;
  virtual int actionDim() const = 0;
  // A new episode, reproducible for a seed; returns its first observation.
  virtual std::vector<float> reset(std::uint64_t seed) = 0;
  // Actions outside [-1, 1] are clipped; a wrong length or a non-finite value
  // throws modex::Error and nothing is simulated.
  virtual EnvStep step(const std::vector<float>& action) = 0;
};

}  // namespace modex::rl

#include "modex/rl/inhand_task.h"

#include <cmath>

#include "modex/core/error.h"

namespace modex::rl {

namespace {
constexpr double kPositionScale = 1 / 0.05;  // m -> of order one
}

InHandRlTask::InHandRlTask(const std::string& task, InHandOptions options) : env_(task, options) {}

std::vector<float> InHandRlTask::observation() const {
  const Eigen::VectorXd s = env_.state();
  const Eigen::Vector3d goal = env_.goalPosition();
  std::vector<float> o(kInHandObservationDim);
  for (int i = 0; i < 6; ++i) {  // 5 fingertips, then the object's position
    for (int k = 0; k < 3; ++k) o[3 * i + k] = static_cast<float>((s[3 * i + k] - goal[k]) * kPositionScale);
  }
  const Eigen::Vector3d axis = s.segment<3>(kInHandObjectAxis).normalized();
  const Eigen::Vector3d goal_axis = env_.goalAxis();
  for (int k = 0; k < 3; ++k) {
    o[kInHandObjectAxis + k] = static_cast<float>(axis[k]);
    o[kInHandStateDim + k] = static_cast<float>(goal_axis[k]);
  }
  return o;
}

std::vector<float> InHandRlTask::reset(std::uint64_t seed) {
  env_.reset(seed);
  solved_ = env_.outcome().solved;
  return observation();
}

EnvStep InHandRlTask::step(const std::vector<float>& action) {
  if (static_cast<int>(action.size()) != actionDim()) {
    throw Error("an in-hand action of " + std::to_string(action.size()) + " values, the hand takes " +
                std::to_string(actionDim()));
  }
  Eigen::VectorXd a(actionDim());
  for (int k = 0; k < actionDim(); ++k) a[k] = action[k];
  const InHandStep r = env_.step(a);  // checks finiteness and the episode's end
  solved_ = solved_ || r.outcome.solved;
  EnvStep s;
  s.observation = observation();
  s.reward = static_cast<float>(r.outcome.reward);
  s.success = r.outcome.solved;
  s.error = 1 - r.outcome.cos;
  s.terminal = r.outcome.dropped;
  s.truncated = r.done && !s.terminal;
  return s;
}

InHandPolicyEvaluation evaluateInHandPolicy(InHandRlTask& task, const InHandPolicyFn& policy, int episodes,
                                            std::uint64_t seed) {
  if (episodes <= 0) throw Error("an in-hand evaluation needs episodes > 0");
  InHandPolicyEvaluation e;
  e.episodes = episodes;
  for (int i = 0; i < episodes; ++i) {
    std::vector<float> o = task.reset(seed + static_cast<std::uint64_t>(i));
    double ret = 0;
    EnvStep s;
    do {
      s = task.step(policy(o));
      ret += s.reward;
      o = s.observation;
    } while (!s.terminal && !s.truncated);
    e.success_rate += task.solvedSoFar();
    e.task_reward += ret;
    e.drop_rate += s.terminal;
    e.final_cos += task.env().outcome().cos;
  }
  e.success_rate /= episodes;
  e.task_reward /= episodes;
  e.drop_rate /= episodes;
  e.final_cos /= episodes;
  return e;
}

}  // namespace modex::rl

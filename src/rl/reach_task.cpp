#include "modex/rl/reach_task.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "modex/core/error.h"

namespace modex::rl {

ObservationNormaliser ObservationNormaliser::fromData(const TransitionSet& data) {
  if (data.size() == 0) throw Error("an observation normaliser needs data");
  const int d = data.state_dim;
  ObservationNormaliser n;
  n.mean.assign(d, 0.f);
  n.std.assign(d, 0.f);
  std::vector<double> sum(d, 0), sq(d, 0);
  for (size_t r = 0; r < data.size(); ++r) {
    for (int k = 0; k < d; ++k) {
      const double v = data.states[r * d + k];
      sum[k] += v;
      sq[k] += v * v;
    }
  }
  for (int k = 0; k < d; ++k) {
    const double m = sum[k] / data.size();
    n.mean[k] = static_cast<float>(m);
    n.std[k] = static_cast<float>(std::max(1e-4, std::sqrt(std::max(0.0, sq[k] / data.size() - m * m))));
  }
  return n;
}

ReachTask::ReachTask(std::shared_ptr<const SimModel> sim, Setting setting, std::vector<Eigen::VectorXf> targets,
                     ObservationNormaliser normaliser, ReachTaskConfig config)
    : hand_(std::move(sim)),
      setting_(setting),
      pool_(std::move(targets)),
      norm_(std::move(normaliser)),
      config_(config),
      state_dim_(hand_.stateDim()),
      threshold_(hand_.description().success_threshold_m) {
  if (static_cast<int>(norm_.mean.size()) != state_dim_ || static_cast<int>(norm_.std.size()) != state_dim_) {
    throw Error("the reach task's normaliser has " + std::to_string(norm_.mean.size()) + " dimensions, the hand " +
                std::to_string(state_dim_));
  }
  for (const auto& t : pool_) {
    if (t.size() != state_dim_) throw Error("a reach target of the wrong length in the pool");
  }
  if (config_.max_steps <= 0) throw Error("the reach task needs max_steps > 0");
}

std::vector<Eigen::VectorXf> targetPool(const TransitionSet& data) {
  std::vector<Eigen::VectorXf> pool(data.size());
  for (size_t r = 0; r < data.size(); ++r) {
    pool[r] = Eigen::Map<const Eigen::VectorXf>(&data.next_states[r * data.state_dim], data.state_dim);
  }
  return pool;
}

std::vector<float> ReachTask::reset(std::uint64_t seed) {
  if (pool_.empty()) throw Error("the reach task has no targets to draw from");
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  std::uniform_int_distribution<size_t> pick(0, pool_.size() - 1);
  return reset(seed, pool_[pick(rng)]);
}

std::vector<float> ReachTask::reset(std::uint64_t seed, const Eigen::VectorXf& target) {
  if (target.size() != state_dim_ || !target.allFinite()) {
    throw Error("a reach target must be " + std::to_string(state_dim_) + " finite values");
  }
  plan::startEpisode(hand_, setting_, seed);
  target_ = target;
  steps_ = 0;
  done_ = false;
  measure();
  return observation();
}

void ReachTask::measure() {
  hand_.fingertips(&tips_);
  const int tips = state_dim_ / 3;
  double sum = 0;
  for (int i = 0; i < tips; ++i) {
    sum += (tips_.segment<3>(3 * i) - target_.segment<3>(3 * i).cast<double>()).norm();
  }
  error_ = sum / tips;
}

std::vector<float> ReachTask::observation() const {
  std::vector<float> o(2 * state_dim_);
  for (int k = 0; k < state_dim_; ++k) {
    o[k] = (static_cast<float>(tips_[k]) - norm_.mean[k]) / norm_.std[k];
    o[state_dim_ + k] = (target_[k] - norm_.mean[k]) / norm_.std[k];
  }
  return o;
}

EnvStep ReachTask::step(const std::vector<float>& action) {
  if (done_) throw Error("the reach episode has ended: call reset");
  if (static_cast<int>(action.size()) != actionDim()) {
    throw Error("a reach action of " + std::to_string(action.size()) + " values, the hand takes " +
                std::to_string(actionDim()));
  }
  Eigen::VectorXd a(actionDim());
  for (int k = 0; k < actionDim(); ++k) {
    if (!std::isfinite(action[k])) throw Error("a non-finite reach action (value " + std::to_string(k) + ")");
    a[k] = std::clamp(static_cast<double>(action[k]), -1.0, 1.0);
  }
  std::string why;
  if (!hand_.setAction(a, &why)) throw Error("the hand refused the action: " + why);
  hand_.controlStep(setting_);
  ++steps_;
  measure();
  EnvStep s;
  s.observation = observation();
  s.error = error_;
  s.success = solved();
  s.reward = static_cast<float>(-config_.reward_scale * error_);
  s.terminal = s.success;
  s.truncated = !s.terminal && steps_ >= config_.max_steps;
  done_ = s.terminal || s.truncated;
  return s;
}

plan::ReachSummary evaluateReachPolicy(ReachTask& task, const PolicyFn& policy,
                                       const std::vector<torch::Tensor>& targets, int episodes, std::uint64_t seed) {
  if (episodes <= 0 || static_cast<int>(targets.size()) < episodes) {
    throw Error(std::to_string(episodes) + " episodes need as many targets, got " + std::to_string(targets.size()));
  }
  plan::ReachSummary s;
  std::vector<double> ms;
  for (int e = 0; e < episodes; ++e) {
    const torch::Tensor t = targets[e].to(torch::kFloat32).contiguous();
    const Eigen::VectorXf target = Eigen::Map<const Eigen::VectorXf>(t.data_ptr<float>(), t.numel());
    std::vector<float> obs = task.reset(seed * 100003ULL + static_cast<std::uint64_t>(e), target);
    plan::ReachEpisode ep;
    while (!task.solved() && ep.steps < task.config().max_steps) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::vector<float> a = policy(obs);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      obs = task.step(a).observation;
      ++ep.steps;
    }
    ep.success = task.solved();
    ep.error_m = task.error();
    const Eigen::VectorXd tips = task.hand().fingertips();
    ep.authors_error_m = (tips - target.cast<double>()).norm() / 5.0;  // as plan::authorsReachError
    s.per_episode.push_back(ep);
  }
  plan::summarise(&s, std::move(ms));
  return s;
}

}  // namespace modex::rl

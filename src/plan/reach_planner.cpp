#include "modex/plan/reach_planner.h"

#include <cmath>

#include "modex/core/error.h"

namespace modex::plan {

torch::Tensor SimEnvironment::observe() {
  const Eigen::VectorXf tips = hand_->fingertips().cast<float>();
  return torch::from_blob(const_cast<float*>(tips.data()), {tips.size()}, torch::kFloat32).clone();
}

void SimEnvironment::apply(const torch::Tensor& action) {
  const torch::Tensor a = action.to(torch::kFloat64).contiguous();
  const Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(a.data_ptr<double>(), a.numel());
  std::string why;
  if (!hand_->setAction(v, &why)) throw Error("the planner produced an invalid action: " + why);
  hand_->controlStep(setting_);
}

torch::Tensor checkedTarget(const std::vector<double>& target, const HandDescription& hand) {
  if (static_cast<int>(target.size()) != hand.state_dim) {
    throw Error("target has " + std::to_string(target.size()) + " values; hand '" + hand.name + "' needs " +
                std::to_string(hand.state_dim) + " (x, y, z of each of its " + std::to_string(hand.state_dim / 3) +
                " fingertips)");
  }
  for (size_t i = 0; i < target.size(); ++i) {
    if (!std::isfinite(target[i])) throw Error("target[" + std::to_string(i) + "] is not finite");
  }
  std::vector<float> f(target.begin(), target.end());
  return torch::tensor(f);
}

ReachPlanner::ReachPlanner(const HandDescription& hand, Setting setting, Method method, const PlannerConfig& config,
                           const ModelSet& models)
    : hand_(hand), setting_(setting), method_(method), config_(config) {
  config_.validate(method);
  replaceModels(models);
  optimizer_ = makeOptimizer(method, config_);
}

void ReachPlanner::replaceModels(const ModelSet& models) {
  std::unique_ptr<Dynamics> dynamics;
  SimDynamics* sim = nullptr;
  if (method_ == Method::kSimCem) {
    if (!models.simulator) throw Error("sim_cem needs the hand's simulator");
    auto d = std::make_unique<SimDynamics>(models.simulator, setting_, config_.threads);
    sim = d.get();
    dynamics = std::move(d);
  } else {
    if (!models.forward) throw Error(methodName(method_) + " needs a forward model");
    models.forward->checkFor(hand_, learn::ModelKind::kForward, "the forward model");
    if (models.forward->info().setting != setting_) {
      throw Error("the forward model was trained on " + settingName(models.forward->info().setting) +
                  " data; this planner runs the " + settingName(setting_) + " setting");
    }
    dynamics = std::make_unique<LearnedDynamics>(models.forward, config_.threads);
  }
  if (method_ == Method::kModex) {
    if (!models.inverse) throw Error("modex needs an inverse model (bidirectional planning)");
    models.inverse->checkFor(hand_, learn::ModelKind::kInverse, "the inverse model");
  }
  // every check passed: only now is anything replaced
  models_ = models;
  dynamics_ = std::move(dynamics);
  sim_ = sim;
}

void ReachPlanner::shiftWarmStart(int steps) {
  for (int i = 0; i < steps; ++i) optimizer_->shift();
}

void ReachPlanner::resetWarmStart() { optimizer_->resetMemory(); }

void ReachPlanner::reseed(std::uint64_t seed) { optimizer_->reseed(seed); }

PlanResult ReachPlanner::plan(const torch::Tensor& state, const torch::Tensor& target, const SimHand* simulator) {
  if (sim_) {
    if (!simulator) throw Error("sim_cem plans only against a simulated hand");
    sim_->setStart(*simulator);
  }
  ReachCost cost(target);
  if (method_ == Method::kModex) {
    const Prior prior = inversePrior(*models_.inverse, state, target, config_.horizon, config_.prior_variance_fallback);
    return optimizer_->plan(state, *dynamics_, cost, &prior);
  }
  return optimizer_->plan(state, *dynamics_, cost, nullptr);
}

MpcResult ReachPlanner::reach(HandEnvironment& env, const torch::Tensor& target, const MpcConfig& mpc,
                              const std::atomic<bool>* stop, const std::function<void(const PlanResult&)>& on_plan,
                              const StepCallback& on_step) {
  MpcResult r;
  optimizer_->resetMemory();
  torch::Tensor state = env.observe();
  r.final_error_m = meanFingertipDistance(state, target);
  r.error_m.push_back(r.final_error_m);
  r.authors_error_m.push_back(authorsReachError(state, target));
  while (r.steps < mpc.max_steps && r.final_error_m >= mpc.success_threshold_m) {
    if (stop && stop->load()) {
      r.stopped = true;
      break;
    }
    const PlanResult p = plan(state, target, env.simulator());
    r.step_ms.push_back(p.compute_ms);
    r.samples_per_step = p.samples_used;
    if (on_plan) on_plan(p);
    if (!torch::isfinite(p.actions).all().item<bool>()) throw Error("the plan is not finite; nothing was executed");
    const torch::Tensor action = p.actions[0];
    env.apply(action);  // execute the first action, then replan
    optimizer_->shift();
    ++r.steps;
    const torch::Tensor next = env.observe();
    if (on_step) on_step(state, action, next);
    state = next;
    r.final_error_m = meanFingertipDistance(state, target);
    r.error_m.push_back(r.final_error_m);
    r.authors_error_m.push_back(authorsReachError(state, target));
  }
  r.final_authors_error_m = r.authors_error_m.back();
  r.success = r.final_error_m < mpc.success_threshold_m;
  return r;
}

}  // namespace modex::plan

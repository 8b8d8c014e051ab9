#include "modex/gesture/gesture_planner.h"

#include <chrono>
#include <cmath>
#include <optional>

#include "modex/core/error.h"

namespace modex::gesture {

GestureConfig GestureConfig::defaults(const std::string& hand) {
  GestureConfig c;
  c.planner = plan::PlannerConfig::defaults(Setting::kQuasiStatic, hand);
  // a gesture cost has no zero to reach: more iterations let CEM settle on the pose
  c.planner.iterations = 10;
  c.planner.warm_start = false;
  return c;
}

GesturePlanner::GesturePlanner(const HandDescription& hand, const plan::ModelSet& models, const GestureConfig& config)
    : hand_(hand), models_(models), config_(config) {
  if (!models.forward) throw Error("gestures need a quasi-static forward model");
  models.forward->checkFor(hand, learn::ModelKind::kForward, "the forward model");
  if (models.forward->info().setting != Setting::kQuasiStatic) {
    throw Error("gestures use the quasi-static internal model; the forward model was trained on " +
                settingName(models.forward->info().setting) + " data");
  }
  if (models.inverse) {
    models.inverse->checkFor(hand, learn::ModelKind::kInverse, "the inverse model");
    if (models.inverse->info().setting != Setting::kQuasiStatic) {
      throw Error("gestures use the quasi-static internal model; the inverse model was trained on " +
                  settingName(models.inverse->info().setting) + " data");
    }
  }
  config_.planner.validate(plan::Method::kFmCem);
  if (config_.mpc_steps < 1) throw Error("gesture mpc_steps must be >= 1");
  dynamics_ = std::make_unique<plan::LearnedDynamics>(models.forward, config_.planner.threads);
  cem_ = std::make_unique<plan::CemOptimizer>(config_.planner);
}

namespace {
// The gesture cost of predictions shifted by the model's last observed error.
class OffsetCost : public plan::Cost {
 public:
  OffsetCost(ScriptCost& cost, torch::Tensor offset) : cost_(cost), offset_(std::move(offset)) {}
  torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) override {
    return offset_.defined() ? cost_.evaluate(trajectory + offset_, actions) : cost_.evaluate(trajectory, actions);
  }

 private:
  ScriptCost& cost_;
  torch::Tensor offset_;
};
}  // namespace

plan::PlanResult GesturePlanner::plan(const torch::Tensor& state, ScriptCost& script, const torch::Tensor& offset) {
  const auto t0 = std::chrono::steady_clock::now();
  OffsetCost cost(script, offset);
  cem_->resetMemory();
  plan::PlanResult best = cem_->plan(state, *dynamics_, cost, nullptr);
  if (config_.bidirectional && models_.inverse) {
    // the inverse model's action for the best pose CEM found, as the prior of a second CEM
    // the inverse model is asked for the pose in its own (uncorrected) terms
    const torch::Tensor pose = best.predicted[best.predicted.size(0) - 1];
    const plan::Prior prior =
        plan::inversePrior(*models_.inverse, state, pose, config_.planner.horizon, config_.planner.prior_variance_fallback);
    const plan::PlanResult refined = cem_->plan(state, *dynamics_, cost, &prior);
    const long samples = best.samples_used + refined.samples_used;
    const int iterations = best.iterations + refined.iterations;
    if (refined.cost <= best.cost) best = refined;
    best.samples_used = samples;  // both CEMs count
    best.iterations = iterations;
  }
  best.compute_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return best;
}

GestureResult GesturePlanner::realise(plan::HandEnvironment& env, ScriptCost& cost, const std::atomic<bool>* stop,
                                      const std::function<void(const plan::PlanResult&)>& on_plan) {
  GestureResult r;
  torch::Tensor state = env.observe();
  torch::Tensor offset;
  struct Step {
    double observed_cost;
    torch::Tensor action, predicted;
    double predicted_cost;
  };
  std::optional<Step> best;  // the executed step whose observed pose had the lowest cost
  bool best_is_last = false;
  // the stop flag reaches into every cost call: a stop ends planning within one call
  // (a sandboxed call is interrupted), and the hand keeps the last action it was given
  struct StopGuard {
    ScriptCost& c;
    ~StopGuard() { c.setStop(nullptr); }
  } guard{cost};
  cost.setStop(stop);
  for (int step = 0; step < config_.mpc_steps; ++step) {
    if (stop && stop->load()) {
      r.stopped = true;
      break;
    }
    plan::PlanResult p;
    try {
      p = plan(state, cost, offset);
    } catch (const Stopped&) {
      r.stopped = true;
      break;
    }
    r.step_ms.push_back(p.compute_ms);
    if (on_plan) on_plan(p);
    if (!torch::isfinite(p.actions).all().item<bool>()) throw Error("the gesture plan is not finite; nothing was executed");
    r.action = p.actions[0].clone();
    const torch::Tensor raw = p.predicted[p.predicted.size(0) - 1].clone();
    r.predicted = offset.defined() ? raw + offset : raw;  // what the corrected model expects
    r.predicted_cost = p.cost;
    env.apply(r.action);
    ++r.steps;
    state = env.observe();
    if (config_.correct_offset) offset = state - raw;
    double observed = 0;
    try {
      observed = cost.ofStates(state).item<double>();
    } catch (const Stopped&) {
      r.stopped = true;
      break;
    }
    best_is_last = !best || observed < best->observed_cost;
    if (best_is_last) best = Step{observed, r.action, r.predicted, r.predicted_cost};
  }
  cost.setStop(nullptr);
  if (config_.return_to_best && best && !best_is_last && !r.stopped && !(stop && stop->load())) {
    r.action = best->action;
    r.predicted = best->predicted;
    r.predicted_cost = best->predicted_cost;
    env.apply(r.action);
    ++r.steps;
    r.returned_to_best = true;
    state = env.observe();
  }
  r.final_state = state;
  try {
    r.final_cost = cost.ofStates(state).item<double>();
  } catch (const Error&) {
    if (!r.stopped) throw;
    r.final_cost = std::nan("");  // a stop killed the sandboxed function: no cost to report
  }
  return r;
}

GestureTrial tryGestureInSim(const std::shared_ptr<const SimModel>& sim, GesturePlanner& planner,
                             const GestureConventions& conventions, const LibraryGesture& gesture, std::uint64_t seed,
                             CostSandbox* sandbox) {
  GestureTrial t;
  t.name = gesture.name;
  if (!gesture.trusted() && !sandbox) {
    throw Error("the gesture '" + gesture.name + "' (origin '" + gesture.origin +
                "') is not the package's own: it runs only in the cost sandbox");
  }
  SimHand hand(sim);
  hand.reset(seed);
  plan::SimEnvironment env(&hand, Setting::kQuasiStatic);
  ScriptCost cost(gesture.source, conventions, env.observe(), {}, gesture.trusted() ? nullptr : sandbox);
  t.result = planner.realise(env, cost);
  t.final_qpos.assign(hand.mjdata()->qpos, hand.mjdata()->qpos + sim->mj()->nq);
  if (gesture.check) {
    t.check = evaluateCheck(*gesture.check, conventions, hand);
    t.passed = t.check.passed;
  }
  return t;
}

}  // namespace modex::gesture

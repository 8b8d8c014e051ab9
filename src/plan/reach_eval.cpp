#include "modex/plan/reach_eval.h"

#include <algorithm>
#include <random>

#include "modex/core/error.h"

namespace modex::plan {

std::vector<torch::Tensor> drawTargets(const TransitionSet& held_out, int count, std::uint64_t seed) {
  if (held_out.size() == 0) throw Error("no held-out states to draw targets from");
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, held_out.size() - 1);
  std::vector<torch::Tensor> targets;
  for (int i = 0; i < count; ++i) {
    const size_t row = pick(rng);
    targets.push_back(torch::from_blob(const_cast<float*>(&held_out.next_states[row * held_out.state_dim]),
                                       {held_out.state_dim}, torch::kFloat32)
                          .clone());
  }
  return targets;
}

void startEpisode(SimHand& hand, Setting setting, std::uint64_t seed) {
  hand.reset(seed);
  if (setting == Setting::kQuasiStatic) hand.controlStep(setting);
}

ReachSummary evaluateReach(const HandDescription& hand, Setting setting, Method method, const PlannerConfig& config,
                           const ModelSet& models, const std::vector<torch::Tensor>& targets,
                           const ReachEvalConfig& eval, const std::function<void(int, int)>& progress) {
  if (eval.episodes <= 0) throw Error("episodes must be > 0");
  if (static_cast<int>(targets.size()) < eval.episodes) {
    throw Error(std::to_string(eval.episodes) + " episodes need as many targets, got " + std::to_string(targets.size()));
  }
  std::shared_ptr<const SimModel> sim = models.simulator ? models.simulator : SimModel::load(hand);
  ModelSet m = models;
  m.simulator = sim;
  PlannerConfig cfg = config;
  ReachPlanner planner(hand, setting, method, cfg, m);
  SimHand env_hand(sim);
  for (const ActuatorFault& f : eval.faults) env_hand.setFault(f.actuator, f.kind, f.scale);  // kept across resets
  MpcConfig mpc;
  mpc.max_steps = eval.max_steps > 0 ? eval.max_steps : (setting == Setting::kQuasiStatic ? 1 : 50);
  mpc.success_threshold_m = hand.success_threshold_m;

  ReachSummary s;
  std::vector<double> all_ms;
  for (int e = 0; e < eval.episodes; ++e) {
    startEpisode(env_hand, setting, eval.seed * 100003ULL + static_cast<std::uint64_t>(e));
    SimEnvironment env(&env_hand, setting);
    const MpcResult r = planner.reach(env, targets[e], mpc);
    ReachEpisode ep;
    ep.success = r.success;
    ep.steps = r.steps;
    ep.error_m = r.final_error_m;
    ep.authors_error_m = r.final_authors_error_m;
    double sum = 0;
    for (double ms : r.step_ms) sum += ms;
    ep.ms_per_step = r.step_ms.empty() ? 0 : sum / r.step_ms.size();
    all_ms.insert(all_ms.end(), r.step_ms.begin(), r.step_ms.end());
    if (r.samples_per_step > 0) s.planning_samples = r.samples_per_step;
    s.per_episode.push_back(ep);
    if (progress) progress(e + 1, eval.episodes);
  }
  s.episodes = eval.episodes;
  double succ = 0, err = 0, aerr = 0;
  for (const auto& ep : s.per_episode) {
    succ += ep.success;
    err += ep.error_m;
    aerr += ep.authors_error_m;
  }
  s.success_rate = 100.0 * succ / s.episodes;
  s.reach_error_cm = 100.0 * err / s.episodes;
  s.authors_error_cm = 100.0 * aerr / s.episodes;
  if (!all_ms.empty()) {
    std::nth_element(all_ms.begin(), all_ms.begin() + all_ms.size() / 2, all_ms.end());
    s.ms_per_step = all_ms[all_ms.size() / 2];
  }
  return s;
}

}  // namespace modex::plan

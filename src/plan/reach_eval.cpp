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
  const double threshold = hand.success_threshold_m;
  for (double f : eval.stricter) {
    if (!(f > 0 && f < 1)) throw Error("a stricter threshold is a fraction in (0, 1) of the hand's, got " + std::to_string(f));
  }
  mpc.success_threshold_m = threshold;
  for (double f : eval.stricter) mpc.success_threshold_m = std::min(mpc.success_threshold_m, f * threshold);
  // the first state (0 = the start) whose error is below `limit`, or -1
  auto firstBelow = [](const std::vector<double>& errors, double limit) {
    for (size_t k = 0; k < errors.size(); ++k) {
      if (errors[k] < limit) return static_cast<int>(k);
    }
    return -1;
  };

  ReachSummary s;
  std::vector<double> all_ms;
  for (int e = 0; e < eval.episodes; ++e) {
    const std::uint64_t episode_seed = eval.seed * 100003ULL + static_cast<std::uint64_t>(e);
    startEpisode(env_hand, setting, episode_seed);
    // each episode its own planning stream: it plans the same alone (--check), after longer
    // episodes (the stricter thresholds) or after shorter ones
    planner.reseed(cfg.seed ^ (0x9E3779B97F4A7C15ULL * (episode_seed + 1)));
    SimEnvironment env(&env_hand, setting);
    const auto qpos = [&] {
      const mjData* d = env_hand.mjdata();
      return std::vector<double>(d->qpos, d->qpos + sim->mj()->nq);
    };
    std::vector<double> start_qpos;
    if (eval.keep_poses) start_qpos = qpos();
    const MpcResult r = planner.reach(env, targets[e], mpc);
    // where the hand's own threshold stopped (or would have stopped) the episode
    const int met = firstBelow(r.error_m, threshold);
    const int end = met >= 0 ? met : static_cast<int>(r.error_m.size()) - 1;
    ReachEpisode ep;
    ep.success = met >= 0;
    ep.steps = end;
    ep.error_m = r.error_m[end];
    ep.authors_error_m = r.authors_error_m[end];
    for (double f : eval.stricter) ep.success_stricter.push_back(firstBelow(r.error_m, f * threshold) >= 0);
    if (eval.keep_poses) {
      ep.start_qpos = std::move(start_qpos);
      ep.final_qpos = qpos();
    }
    double sum = 0;
    for (int k = 0; k < end; ++k) sum += r.step_ms[k];
    ep.ms_per_step = end > 0 ? sum / end : 0;
    all_ms.insert(all_ms.end(), r.step_ms.begin(), r.step_ms.begin() + end);
    if (r.samples_per_step > 0) s.planning_samples = r.samples_per_step;
    s.per_episode.push_back(ep);
    if (progress) progress(e + 1, eval.episodes);
  }
  s.stricter = eval.stricter;
  summarise(&s, std::move(all_ms));
  return s;
}

void summarise(ReachSummary* s, std::vector<double> step_ms) {
  s->episodes = static_cast<int>(s->per_episode.size());
  if (s->episodes == 0) throw Error("no episodes to summarise");
  double succ = 0, err = 0, aerr = 0;
  std::vector<double> stricter(s->stricter.size(), 0.0);
  for (const auto& ep : s->per_episode) {
    succ += ep.success;
    err += ep.error_m;
    aerr += ep.authors_error_m;
    for (size_t i = 0; i < stricter.size() && i < ep.success_stricter.size(); ++i) stricter[i] += ep.success_stricter[i];
  }
  s->success_rate = 100.0 * succ / s->episodes;
  s->reach_error_cm = 100.0 * err / s->episodes;
  s->authors_error_cm = 100.0 * aerr / s->episodes;
  s->success_rate_stricter.clear();
  for (double n : stricter) s->success_rate_stricter.push_back(100.0 * n / s->episodes);
  if (!step_ms.empty()) {
    std::nth_element(step_ms.begin(), step_ms.begin() + step_ms.size() / 2, step_ms.end());
    s->ms_per_step = step_ms[step_ms.size() / 2];
  }
}

}  // namespace modex::plan

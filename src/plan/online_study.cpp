#include "modex/plan/online_study.h"

#include "modex/core/error.h"
#include "modex/plan/reach_eval.h"

namespace modex::plan {

OnlineStudyRun runOnlineStudy(std::shared_ptr<const SimModel> sim, const ModelSet& models,
                              const AdaptationScenario& scenario, const std::vector<torch::Tensor>& targets,
                              const OnlineStudyConfig& cfg) {
  if (cfg.block < 1 || cfg.max_steps < 1 || cfg.fault_after < 0) {
    throw Error("online study: block and max_steps must be >= 1, fault_after >= 0");
  }
  const HandDescription& hand = sim->description();
  SimHand sim_hand(sim);
  startEpisode(sim_hand, cfg.setting, cfg.seed);
  SimEnvironment env(&sim_hand, cfg.setting);
  ReachPlanner planner(hand, cfg.setting, Method::kModex, cfg.planner, models);
  std::unique_ptr<OnlineAdapter> adapter;
  if (cfg.adapt) adapter = std::make_unique<OnlineAdapter>(hand, cfg.setting, models, cfg.adaptation);

  OnlineStudyRun run;
  MpcConfig mpc;
  mpc.max_steps = cfg.max_steps;
  mpc.success_threshold_m = hand.success_threshold_m;
  long steps = 0;
  int swaps = 0;
  OnlineStudyBlock b;
  for (size_t t = 0; t < targets.size(); ++t) {
    if (static_cast<int>(t) == cfg.fault_after) {
      if (adapter && !adapter->detector().calibrated()) {
        throw Error("online study: the adapter is still calibrating after " + std::to_string(steps) +
                    " healthy steps (" + std::to_string(cfg.adaptation.calibration_steps) +
                    " needed): raise fault_after or lower the calibration steps");
      }
      for (int id : scenario.actuators) sim_hand.setFault(id, scenario.kind, scenario.scale);
      run.fault_step = steps;
    }
    const int episode = static_cast<int>(t);
    auto on_step = [&](const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& n) {
      ++steps;
      if (!adapter) return;
      const AdaptationStep st = adapter->record(s, a, n, episode);
      if (st.fault_declared && run.declared_step < 0) run.declared_step = steps;
      if (std::optional<AdaptationOutcome> o = adapter->takeOutcome()) {
        run.fine_tune_s += o->seconds;
        if (o->accepted) {
          planner.replaceModels(o->models);  // between two planning steps
          if (run.first_swap_step < 0) run.first_swap_step = steps;
          ++swaps;
        }
      }
    };
    const MpcResult r = planner.reach(env, targets[t], mpc, nullptr, nullptr, on_step);
    if (b.targets == 0) b.first_target = static_cast<int>(t);
    ++b.targets;
    b.success += r.success;
    b.mean_error_mm += 1000 * r.final_error_m;
    if (b.targets == cfg.block || t + 1 == targets.size()) {
      b.success /= b.targets;
      b.mean_error_mm /= b.targets;
      b.steps_end = steps;
      b.swaps = swaps;
      b.phase = adapter ? phaseName(adapter->phase()) : "off";
      run.blocks.push_back(b);
      b = OnlineStudyBlock();
    }
  }
  if (adapter) adapter->waitForFineTune();
  return run;
}

}  // namespace modex::plan

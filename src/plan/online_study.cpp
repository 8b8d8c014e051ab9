#include "modex/plan/online_study.h"

#include <cstdio>

#include "modex/core/error.h"
#include "modex/plan/reach_eval.h"

namespace modex::plan {

OnlineBlocks::OnlineBlocks(int block, int total_targets) : block_(block), total_(total_targets) {
  if (block < 1 || total_targets < 1) throw Error("online study: block and the number of targets must be >= 1");
}

void OnlineBlocks::add(bool reached, double final_error_m, long steps_end, int swaps, const std::string& phase) {
  if (seen_ >= total_) throw Error("online study: more targets than the " + std::to_string(total_) + " announced");
  if (open_.targets == 0) open_.first_target = seen_;
  ++seen_;
  ++open_.targets;
  open_.success += reached;
  open_.mean_error_mm += 1000 * final_error_m;
  if (open_.targets == block_ || seen_ == total_) {
    open_.success /= open_.targets;
    open_.mean_error_mm /= open_.targets;
    open_.steps_end = steps_end;
    open_.swaps = swaps;
    open_.phase = phase;
    blocks_.push_back(open_);
    open_ = OnlineStudyBlock();
  }
}

std::vector<torch::Tensor> targetsUnderFault(std::shared_ptr<const SimModel> sim, const AdaptationScenario& scenario,
                                              Setting setting, int count, std::uint64_t seed) {
  AdaptationConfig ac;
  ac.setting = setting;
  const TransitionSet pool = exploreWithFault(sim, scenario, ac, 4 * count, seed + 4242);
  return drawTargets(pool, count, seed + 17);
}

const char* const kOnlineStudyCsvHeader =
    "hand,setting,scenario,adapt,block,first_target,targets,success,mean_error_mm,steps_end,swaps,phase,"
    "fault_step,declared_step,first_swap_step,seed";

const std::vector<size_t>& onlineStudyKeyColumns() {
  static const std::vector<size_t> columns{0, 1, 2, 3, 15};
  return columns;
}

std::string onlineStudyRunKey(const std::string& hand, Setting setting, const std::string& scenario, bool adapt,
                              std::uint64_t seed) {
  return hand + "|" + settingName(setting) + "|" + scenario + "|" + (adapt ? "on" : "off") + "|" + std::to_string(seed);
}

std::string onlineStudyCsvRows(const std::string& hand, Setting setting, const std::string& scenario, bool adapt,
                               const OnlineStudyRun& run, std::uint64_t seed) {
  std::string rows;
  for (size_t i = 0; i < run.blocks.size(); ++i) {
    const auto& b = run.blocks[i];
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s,%s,%s,%s,%zu,%d,%d,%.3f,%.2f,%ld,%d,%s,%ld,%ld,%ld,%llu\n", hand.c_str(),
                  settingName(setting).c_str(), scenario.c_str(), adapt ? "on" : "off", i, b.first_target, b.targets,
                  b.success, b.mean_error_mm, b.steps_end, b.swaps, b.phase.c_str(), run.fault_step, run.declared_step,
                  run.first_swap_step, static_cast<unsigned long long>(seed));
    rows += buf;
  }
  return rows;
}

OnlineStudySummary summariseOnlineStudy(const OnlineStudyRun& run, int fault_after) {
  OnlineStudySummary s;
  int healthy_blocks = 0;
  for (const auto& b : run.blocks) {
    if (b.first_target + b.targets <= fault_after) {
      s.healthy_success += b.success, ++healthy_blocks;
    } else if (s.recovered_after < 0 && healthy_blocks > 0 && b.first_target >= fault_after &&
               b.success >= s.healthy_success / healthy_blocks - 0.10) {
      s.recovered_after = b.steps_end - run.fault_step;
    }
  }
  if (healthy_blocks > 0) s.healthy_success /= healthy_blocks;
  return s;
}

std::string describeOnlineStudy(const OnlineStudyRun& run, int fault_after) {
  if (run.blocks.empty()) return "no targets";
  const OnlineStudySummary s = summariseOnlineStudy(run, fault_after);
  const auto& last = run.blocks.back();
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "healthy success %.2f, last block %.2f (%.1f mm); declared %ld, first swap %ld steps after the fault; "
                "success within 10 points of healthy %s%ld steps after it",
                s.healthy_success, last.success, last.mean_error_mm,
                run.declared_step < 0 ? -1 : run.declared_step - run.fault_step,
                run.first_swap_step < 0 ? -1 : run.first_swap_step - run.fault_step,
                s.recovered_after < 0 ? "never: " : "by the end of the block ", s.recovered_after);
  return buf;
}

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
  long steps = 0, fine_tune_since = -1;
  int swaps = 0;
  OnlineBlocks blocks(cfg.block, static_cast<int>(targets.size()));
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
      if (!adapter->fineTuning()) {
        fine_tune_since = -1;
      } else if (fine_tune_since < 0) {
        fine_tune_since = steps;
      } else if (cfg.fine_tune_steps > 0 && steps - fine_tune_since >= cfg.fine_tune_steps) {
        adapter->waitForFineTune();  // a fine-tune spans at most fine_tune_steps of the stream
      }
      if (std::optional<AdaptationOutcome> o = adapter->takeOutcome()) {
        fine_tune_since = -1;
        run.fine_tune_s += o->seconds;
        if (o->accepted) {
          planner.replaceModels(o->models);  // between two planning steps
          if (run.first_swap_step < 0) run.first_swap_step = steps;
          ++swaps;
        }
      }
    };
    const MpcResult r = planner.reach(env, targets[t], mpc, nullptr, nullptr, on_step);
    blocks.add(r.success, r.final_error_m, steps, swaps, adapter ? phaseName(adapter->phase()) : "off");
  }
  if (adapter) adapter->waitForFineTune();
  run.blocks = blocks.blocks();
  return run;
}

}  // namespace modex::plan

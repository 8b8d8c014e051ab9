// The online adaptation study (issue 16, item 4), in-process: a simulated hand
// reaches a stream of targets without being reset; after `fault_after` targets a
// fault is injected; MPC goes on, with or without online adaptation (the same
// OnlineAdapter as planner_node's ~adapt). Success and error per block of targets,
// and when the fault was declared, the first adapted model swapped in, and success
// came back.
#pragma once
#include <vector>

#include "modex/plan/adaptation_study.h"
#include "modex/plan/online_adaptation.h"

namespace modex::plan {

struct OnlineStudyConfig {
  Setting setting = Setting::kQuasiStatic;
  int fault_after = 100;   // targets reached on the healthy hand first
  int block = 25;          // targets per row
  int max_steps = 3;       // MPC steps per target
  bool adapt = true;
  OnlineAdaptationConfig adaptation;
  PlannerConfig planner;
  std::uint64_t seed = 0;
};

struct OnlineStudyBlock {
  int first_target = 0, targets = 0;
  double success = 0;        // fraction of the block's targets reached
  double mean_error_mm = 0;  // final mean fingertip distance
  long steps_end = 0;        // executed steps at the block's end
  int swaps = 0;             // adapted models in use at the block's end
  std::string phase;         // the adapter's phase at the block's end ("off": no adaptation)
};

struct OnlineStudyRun {
  std::vector<OnlineStudyBlock> blocks;
  long fault_step = -1;      // executed steps when the fault was injected
  long declared_step = -1, first_swap_step = -1;  // -1: never
  double fine_tune_s = 0;    // wall time of all fine-tunes
};

// `targets` in order (the stream); `models`: forward and inverse (MoDex).
OnlineStudyRun runOnlineStudy(std::shared_ptr<const SimModel> sim, const ModelSet& models,
                              const AdaptationScenario& scenario, const std::vector<torch::Tensor>& targets,
                              const OnlineStudyConfig& config);

}  // namespace modex::plan

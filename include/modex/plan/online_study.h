// The online adaptation study (issue 16, item 4): a simulated hand reaches a
// stream of targets without being reset; after `fault_after` targets a fault is
// injected; MPC goes on, with or without online adaptation (the same
// OnlineAdapter as planner_node's ~adapt). Success and error per block of targets,
// and when the fault was declared, the first adapted model swapped in, and success
// came back. runOnlineStudy runs it in-process; online_adaptation_study_node runs
// the same stream through ROS (sim_hand_node in lockstep, planner_node ~adapt).
// Both use the targets, blocks, CSV rows and summary below.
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
  // In-process the stream is not paced (hundreds of steps a second), so how many steps a
  // background fine-tune spans would depend on the machine's load. A fine-tune is taken
  // after at most this many executed steps (the study waits for it then); about what one
  // spans at lockstep through ROS (100-200 steps) or on a 10 Hz hand (10-20 s). 0: never wait.
  int fine_tune_steps = 100;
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

// Per-target outcomes gathered into blocks of `block` targets.
class OnlineBlocks {
 public:
  OnlineBlocks(int block, int total_targets);
  // steps_end: executed steps after this target; swaps, phase: the adapter's then ("off": none).
  void add(bool reached, double final_error_m, long steps_end, int swaps, const std::string& phase);
  const std::vector<OnlineStudyBlock>& blocks() const { return blocks_; }

 private:
  int block_, total_, seen_ = 0;
  OnlineStudyBlock open_;
  std::vector<OnlineStudyBlock> blocks_;
};

// The stream: `count` targets drawn from exploration under the fault, so the faulty
// hand can reach every one of them (a fatigued position servo cannot reach the
// whole healthy range); the same with and without adaptation, in-process or not.
std::vector<torch::Tensor> targetsUnderFault(std::shared_ptr<const SimModel> sim, const AdaptationScenario& scenario,
                                              Setting setting, int count, std::uint64_t seed);

// adaptation_online.csv: a row per block.
extern const char* const kOnlineStudyCsvHeader;
std::string onlineStudyCsvRows(const std::string& hand, Setting setting, const std::string& scenario, bool adapt,
                               const OnlineStudyRun& run, std::uint64_t seed);
// Columns of the header that name a run (hand, setting, scenario, adapt, seed), for resuming.
const std::vector<size_t>& onlineStudyKeyColumns();
std::string onlineStudyRunKey(const std::string& hand, Setting setting, const std::string& scenario, bool adapt,
                              std::uint64_t seed);

struct OnlineStudySummary {
  double healthy_success = 0;  // mean over the blocks before the fault
  long recovered_after = -1;   // executed steps from the fault to the end of the first block after it
                               // within 10 points of healthy; -1: never
};
OnlineStudySummary summariseOnlineStudy(const OnlineStudyRun& run, int fault_after);
// One line: healthy and last-block success, when the fault was declared, swapped, recovered.
std::string describeOnlineStudy(const OnlineStudyRun& run, int fault_after);

// `targets` in order (the stream); `models`: forward and inverse (MoDex).
OnlineStudyRun runOnlineStudy(std::shared_ptr<const SimModel> sim, const ModelSet& models,
                              const AdaptationScenario& scenario, const std::vector<torch::Tensor>& targets,
                              const OnlineStudyConfig& config);

}  // namespace modex::plan

// The paper's adaptation study (its Fig. 4(b)): after an actuator breaks (its
// command forced to 0) or fatigues (its command scaled), the forward model is
// fine-tuned on 1,000 samples gathered under the fault and evaluated on 500
// others; its one-step prediction error before the fault, right after it (the
// unchanged model), and after each fine-tune epoch.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "modex/core/explore.h"
#include "modex/learn/trainer.h"

namespace modex::plan {

struct AdaptationScenario {
  std::string name;            // e.g. "broken FDS2", "fatigue 0.6"
  FaultKind kind = FaultKind::kBroken;
  std::vector<int> actuators;  // indices into the hand's actuators
  double scale = 1.0;          // fatigue: the command's factor
};

// Broken: `broken` actuators (names; empty: four spread evenly over the hand's
// actuator list, which runs wrist -> thumb -> fingers on every hand); fatigue: each
// level on the `fatigue_group` (names; empty: every actuator). Unknown names:
// modex::Error listing the hand's actuators.
std::vector<AdaptationScenario> adaptationScenarios(const HandDescription& hand, const std::vector<std::string>& broken,
                                                    const std::vector<double>& fatigue_levels,
                                                    const std::vector<std::string>& fatigue_group);

struct AdaptationConfig {
  Setting setting = Setting::kQuasiStatic;
  int finetune_samples = 1000;  // the paper's
  int eval_samples = 500;       // the paper's
  int finetune_epochs = 30;
  int episode_length = 50;
  std::uint64_t seed = 0;
  int threads = 1;              // torch threads while fine-tuning
};

// Transitions gathered on a hand with the scenario's fault (random exploration as
// explore(): the same settings), `count` of them, episodes seeded from `seed`.
TransitionSet exploreWithFault(std::shared_ptr<const SimModel> model, const AdaptationScenario& scenario,
                               const AdaptationConfig& config, int count, std::uint64_t seed);

struct AdaptationCurve {
  AdaptationScenario scenario;
  double healthy_error_mm = 0;   // the model on healthy evaluation data (before the fault)
  double unchanged_error_mm = 0; // the same model on the fault's evaluation data (right after it)
  std::vector<double> epoch_error_mm;  // after each fine-tune epoch, on the fault's evaluation data
  double finetune_s = 0;
};

// One scenario: data under the fault, the unchanged model's error, fine-tuning a
// copy of `model` (the original is not changed) epoch by epoch. One-step RMS error
// over the fingertip coordinates, in mm.
AdaptationCurve runAdaptationScenario(std::shared_ptr<const SimModel> sim, learn::InternalModel& model,
                                      const TransitionSet& healthy_eval, const AdaptationScenario& scenario,
                                      const AdaptationConfig& config);

}  // namespace modex::plan

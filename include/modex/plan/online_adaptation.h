// Online adaptation of the internal model while the hand keeps working.
//
// The control loop hands every executed step (s, a, s') to an OnlineAdapter. It
// compares s' with the forward model's prediction f(s, a): the residual, the RMS
// over the fingertip coordinates, in metres, averaged over the last `window`
// steps. Its threshold is learned from healthy steps (the first
// `calibration_steps` the adapter sees, unless one is given). When the smoothed
// residual stays above it for `window` steps, a fault is declared: the adapter
// keeps the transitions from then on, and every `refit_every` new ones it
// fine-tunes copies of the forward (and inverse) model on them with the
// trainer's code, in a background thread at the lowest CPU priority, so the
// control loop never waits for a training. The copies are validated on held-out
// transitions of the fault; one that predicts them worse than the model in use is
// not offered. The control loop takes a finished fine-tune's outcome between
// planning steps (takeOutcome) and swaps the models there. No ROS in here:
// planner_node and the tests use it alike.
#pragma once
#include <torch/torch.h>

#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "modex/core/dataset.h"
#include "modex/plan/reach_planner.h"

namespace modex::plan {

struct OnlineAdaptationConfig {
  int calibration_steps = 200;   // healthy steps the threshold is learned from
  double threshold_m = 0;        // > 0: this threshold on the smoothed residual, no calibration
  double threshold_factor = 1.5; // learned threshold: factor x max(largest healthy smoothed residual,
                                 //   healthy mean + 4 standard errors of a window's mean)
  int window = 10;               // steps of the residual's moving average, and of the fault's persistence
  int min_samples = 100;         // transitions under the fault before the first fine-tune
  int refit_every = 100;         // new transitions between two fine-tunes
  int buffer_capacity = 5000;    // the oldest transitions go first
  int refine_until = 1000;       // after a recovery, go on collecting and fine-tuning every refit_every until the
                                 //   fault's buffer holds this many (the paper's 1,000 fine-tune samples): the
                                 //   first adapted model saw a few hundred; 0: stop at the recovery
  int epochs = 30;               // per fine-tune (the paper's adaptation study: 30)
  double learning_rate = 1e-4;   // the trainer's (Adam)
  int horizon = 0;               // forward windows; 0: the trainer's default for the setting
  double holdout_fraction = 0.2; // of the fault's episodes, to validate a fine-tune
  bool adapt_inverse = true;     // fine-tune the inverse model too (when there is one)
  std::string output_dir;        // adapted models are written here with their provenance; empty: not written
  std::uint64_t seed = 0;
  void validate() const;         // throws modex::Error naming the field
};

enum class AdaptationPhase {
  kCalibrating,  // learning the healthy residual
  kHealthy,      // the residual is below the threshold
  kFault,        // a fault was declared: collecting and fine-tuning
  kRecovered,    // an adapted model is in use and the residual is below the threshold again
};
std::string phaseName(AdaptationPhase phase);

// Declares a fault when the moving average of the residual stays above the
// threshold for `window` consecutive steps, and a recovery when it stays below for as long.
class ResidualDetector {
 public:
  ResidualDetector(int window, int calibration_steps, double threshold_factor, double given_threshold_m = 0);
  struct Reading {
    double residual_m = 0, smoothed_m = 0;
    bool above = false;  // smoothed > threshold (false while calibrating)
    bool persistent = false;  // above, or below, for `window` steps in a row
  };
  Reading add(double residual_m);
  bool calibrated() const { return threshold_m_ > 0; }
  double threshold_m() const { return threshold_m_; }
  double healthyMean_m() const { return healthy_mean_m_; }
  int runLength() const { return run_; }  // consecutive steps on the current side of the threshold

 private:
  int window_, calibration_steps_;
  double factor_;
  double threshold_m_ = 0, healthy_mean_m_ = 0;
  std::deque<double> recent_;
  double recent_sum_ = 0;
  std::vector<double> healthy_smoothed_;  // during calibration
  double healthy_sum_ = 0, healthy_sq_sum_ = 0;
  long healthy_count_ = 0;
  int run_ = 0;          // consecutive steps on the same side of the threshold
  bool last_above_ = false;
};

// What the adapter says after each step: for a topic, diagnostics and logs.
struct AdaptationStep {
  long step = 0;                  // steps recorded so far
  double residual_m = 0, smoothed_m = 0, threshold_m = 0;
  AdaptationPhase phase = AdaptationPhase::kCalibrating;
  bool fault_declared = false;    // on this step
  bool recovered = false;         // on this step
  bool fine_tuning = false;       // a fine-tune is running in the background
  long buffered = 0;              // transitions kept under the fault
  int swaps = 0;                  // accepted fine-tunes so far
};

// A finished fine-tune. accepted: its forward model predicts the held-out
// transitions better than the one in use; `models` then holds the new set.
struct AdaptationOutcome {
  bool accepted = false;
  std::string message;            // why not, or what was swapped
  ModelSet models;                // accepted: the models to plan with from now on
  long fault_step = 0;            // the step at which the fault was declared
  long samples = 0;               // transitions it was fine-tuned on (held-out ones not counted)
  long held_out = 0;
  double forward_before_mm = 0, forward_after_mm = 0;  // one-step RMS on the held-out transitions
  bool inverse_swapped = false;
  double inverse_before = 0, inverse_after = 0;        // action MAE on the held-out transitions
  std::vector<std::string> files; // written model files
  double seconds = 0;             // the fine-tune's wall time
};

class OnlineAdapter {
 public:
  // models.forward is required (the residual's predictor); models.inverse optional.
  OnlineAdapter(const HandDescription& hand, Setting setting, const ModelSet& models,
                const OnlineAdaptationConfig& config);
  ~OnlineAdapter();  // waits for a running fine-tune
  OnlineAdapter(const OnlineAdapter&) = delete;
  OnlineAdapter& operator=(const OnlineAdapter&) = delete;

  // One executed step: state and next state [S], action [A]; `episode` groups the
  // steps of one reach (windows never cross episodes). A forward pass and
  // bookkeeping; it may start a fine-tune in the background, never waits for one.
  // Non-finite or wrongly sized input: modex::Error, nothing recorded.
  AdaptationStep record(const torch::Tensor& state, const torch::Tensor& action, const torch::Tensor& next_state,
                        int episode);
  // A finished fine-tune's outcome, once; if accepted, the adapter predicts with its models from now on.
  std::optional<AdaptationOutcome> takeOutcome();
  bool fineTuning() const;
  const ModelSet& models() const { return models_; }
  const ResidualDetector& detector() const { return detector_; }
  AdaptationPhase phase() const { return phase_; }
  // Blocks until a running fine-tune has finished (tests, shutdown).
  void waitForFineTune();

 private:
  void startFineTune();
  AdaptationOutcome runFineTune(const TransitionSet& data, std::shared_ptr<learn::InternalModel> forward,
                                std::shared_ptr<learn::InternalModel> inverse, long fault_step, int generation) const;

  HandDescription hand_;
  Setting setting_;
  ModelSet models_;
  OnlineAdaptationConfig config_;
  ResidualDetector detector_;
  AdaptationPhase phase_ = AdaptationPhase::kCalibrating;
  long steps_ = 0, fault_step_ = 0;
  int swaps_ = 0, swaps_at_fault_ = 0, generation_ = 0;
  TransitionSet buffer_;                // under the fault
  long since_fit_ = 0;                  // transitions added since the last fine-tune started
  struct Recent { std::vector<float> s, a, n; int episode, step; };
  std::deque<Recent> recent_;           // the last `window` steps: the fault's first ones
  int last_episode_ = -1, episode_step_ = 0;

  mutable std::mutex mutex_;            // guards outcome_ and running_
  std::optional<AdaptationOutcome> outcome_;
  bool running_ = false;
  std::thread worker_;
};

// A deep copy of a model (its own network), for training it without touching the original.
std::shared_ptr<learn::InternalModel> copyModel(learn::InternalModel& model);

}  // namespace modex::plan

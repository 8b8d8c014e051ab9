// Trains forward and inverse models from exploration data.
//   forward: multi-step discounted loss  sum_t alpha^t ||f^(t)(s_0, a_0..t) - s_{t+1}||^2 / sum_t alpha^t
//            over windows of `horizon` steps (normalised state space; S = 1 quasi-static);
//   inverse: L1 loss |g(s_t, s_{t+1}) - a_t|, and sigma = E|a - g| per action on held-out data.
// Adam, ReduceLROnPlateau on the validation loss, early stopping, a checkpoint
// each epoch from which a killed training resumes.
#pragma once
#include <functional>
#include <optional>

#include "modex/core/dataset.h"
#include "modex/learn/internal_model.h"

namespace modex::learn {

struct TrainConfig {
  ModelKind kind = ModelKind::kForward;
  std::vector<int> hidden = {256, 256, 256, 256};
  int epochs = 100;
  int batch_size = 64;
  double learning_rate = 1e-4;
  int horizon = 0;          // forward windows; 0: 1 quasi-static, 10 sequential
  double discount = 0.95;   // alpha
  double validation_fraction = 0.1;
  int plateau_patience = 3;     // ReduceLROnPlateau
  double plateau_factor = 0.8;
  int early_stop_patience = 10; // epochs without a better validation loss
  std::uint64_t seed = 0;
  int threads = 1;              // each batch split across this many threads (one core each), same statistics
  std::string checkpoint_path;  // empty: no checkpoints
  bool resume = true;           // continue from checkpoint_path if it is there

  int effectiveHorizon(Setting s) const { return horizon > 0 ? horizon : (s == Setting::kQuasiStatic ? 1 : 10); }
  nlohmann::json toJson() const;
  static TrainConfig fromJson(const nlohmann::json& j);  // missing fields keep their defaults
  void validate() const;                                  // throws modex::Error naming the field
};

// The authors' defaults for a model kind and setting: [256]x4 (quasi-static
// forward: [128, 256, 256, 256]), 100 epochs (quasi-static 300), the rest as above.
TrainConfig defaultTrainConfig(ModelKind kind, Setting setting);

struct EpochReport {
  int epoch = 0;  // 1-based
  int epochs = 0;
  double train_loss = 0, validation_loss = 0;
  double validation_mse_m2 = 0;  // forward: one-step prediction MSE in metres^2; inverse: action MAE
  double learning_rate = 0;
  double elapsed_s = 0, eta_s = 0;
  long samples = 0;  // windows (forward) or pairs (inverse) trained on
  bool improved = false;
  Mlp net{nullptr};  // the network after this epoch (to evaluate it elsewhere); valid during the callback
};
// Return false to stop training after this epoch.
using EpochCallback = std::function<bool(const EpochReport&)>;

struct TrainResult {
  ModelInfo info;
  Mlp net{nullptr};
  int epochs_run = 0;
  int resumed_from_epoch = 0;  // 0: started fresh
  bool stopped_early = false;
  std::vector<EpochReport> history;
};

TrainResult train(const TransitionSet& data, const TrainConfig& config, const nlohmann::json& provenance = {},
                  const EpochCallback& on_epoch = nullptr);

// Fine-tunes a trained model on new data (the adaptation study), same losses.
TrainResult fineTune(InternalModel& model, const TransitionSet& data, const TrainConfig& config,
                     const nlohmann::json& provenance = {}, const EpochCallback& on_epoch = nullptr);

// Held-out quality of a model on a data set.
struct Evaluation {
  double loss = 0;     // the training loss on these data
  double mse_m2 = 0;   // forward: one-step MSE (metres^2, mean over dims); inverse: action MAE
  std::vector<double> mean_abs_error;  // per output dimension (metres or action units)
  long samples = 0;
};
Evaluation evaluate(InternalModel& model, const TransitionSet& data, int horizon = 1, double discount = 0.95);

// The forward model's loss on one batch of windows: exposed for tests. Its gradient (formed by
// hand, not by autograd) reaches the net's parameters only: none flows to the inputs, and
// there are no second derivatives.
// states_n [B, S+1... ] as a list: s0_n [B, S]; actions [B, H, A]; targets_n [B, H, S].
torch::Tensor multiStepLoss(Mlp& net, const torch::Tensor& s0_n, const torch::Tensor& actions,
                            const torch::Tensor& targets_n, double discount);

}  // namespace modex::learn

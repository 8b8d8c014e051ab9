// Learned dynamics for in-hand reorientation (the paper's third experiment):
// s' = f(s, a) over the 21-dimensional in-hand state (5 fingertips, object
// position, object axis) and the MyoHand's 39 muscles, in four variants:
//   ours          the pretrained hand model (15 + 39 -> 15), frozen, feeding an
//                 external MLP [predicted hand state, object state] (21) -> next state (21)
//                 (residual, the default: the MLP predicts the change to [predicted hand, object])
//   ours_end2end  the same, the hand model trained too
//   pddm          one monolithic MLP (21 + 39 -> 21), one-step loss
//   pddm_msl      the same with the multi-step loss
// All are trained with the discounted multi-step loss of the reach models
// (horizon 1 for pddm) in normalised state space, warm-started across the
// online loop's iterations, and saved as self-describing files.
#pragma once
#include <torch/torch.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "modex/core/dataset.h"
#include "modex/core/inhand_layout.h"
#include "modex/learn/internal_model.h"

namespace modex::learn {

enum class InHandMethod { kOurs, kOursEnd2End, kPddm, kPddmMsl };
const std::vector<std::string>& inhandMethodNames();  // ours, ours_end2end, pddm, pddm_msl
InHandMethod parseInHandMethod(const std::string& name);  // unknown: modex::Error listing the known ones
std::string inhandMethodName(InHandMethod m);
inline bool isFactorized(InHandMethod m) { return m == InHandMethod::kOurs || m == InHandMethod::kOursEnd2End; }

constexpr int kInHandModelFormatVersion = 1;
constexpr int kInHandHandDim = 15;  // the MyoHand's fingertips: its hand model's state (inhandLayout("myohand"))

// What an in-hand model file says about itself.
struct InHandModelInfo {
  InHandMethod method = InHandMethod::kOurs;
  std::string task;          // target2 | reorient8 | reorient100 (MyoHand); rotate_<object> (XHAND)
  std::string hand = "myohand";  // which in-hand state layout (inhand_layout.h) the model is over
  int state_dim = 21, action_dim = 39;
  int frames_per_step = 5;
  std::vector<int> hidden;   // the external MLP (factorized) or the monolithic one
  // The MLP predicts the change of the state (factorized: from [predicted hand state,
  // current object state]) rather than the next state itself: an untrained net then
  // predicts "nothing moves", which a small object step is close to. Files without
  // the field are absolute (written before it existed).
  bool residual = false;
  // The state's change over the previous step as an extra input of the external
  // (or monolithic) net: the 21-d state has no velocities, so a net without it cannot
  // tell an object at rest from one in flight (an option beyond the paper; files
  // without the field have none). velocity_std: the change's spread, per dimension,
  // which scales that input.
  bool velocity_input = false;
  std::vector<float> velocity_std;
  std::vector<float> state_mean, state_std;  // per state dimension
  nlohmann::json hand_model;  // factorized: the info of the hand model it was built on (and its file)
  nlohmann::json training, provenance;

  const InHandLayout& layout() const { return inhandLayout(hand); }
  nlohmann::json toJson() const;
  static InHandModelInfo fromJson(const nlohmann::json& j, const std::string& where);
};

// The network in normalised state space: next_n = f(state_n, action[, velocity_n]),
// velocity_n = state_n - previous state_n (zero at an episode's first step).
struct InHandNetImpl : torch::nn::Module {
  // The layers only: factorized methods need the hand model's architecture
  // (its weights come from the caller: a copy of the pretrained model, or a
  // saved file); monolithic ones get hand_architecture = nullptr.
  InHandNetImpl(const InHandModelInfo& info, const ModelInfo* hand_architecture);
  // velocity_n: [N, S], used by a velocity-input net (undefined: zero), ignored by others
  torch::Tensor forward(const torch::Tensor& state_n, const torch::Tensor& action,
                        const torch::Tensor& velocity_n = torch::Tensor());
  // The hand model's own normalisation, as affine maps from and to this model's:
  // hand_n = state_n[:hand_dim] * to_hand_scale + to_hand_shift, and back.
  torch::Tensor handInput(const torch::Tensor& state_n) const;
  torch::Tensor handOutputToState(const torch::Tensor& hand_next_n) const;

  bool factorized = false, residual = false, velocity_input = false;
  int hand_dim = 0, state_dim = 0;  // the hand part of the state (the layout's), the whole state
  // monolithic: external alone, over [state_n, action (, velocity)]; factorized: over
  // [predicted hand, object (, velocity)]
  Mlp hand{nullptr}, external{nullptr};
  torch::Tensor to_hand_scale, to_hand_shift, from_hand_scale, from_hand_shift;
  torch::Tensor velocity_scale;  // velocity input = velocity_n * velocity_scale (= state_std / velocity_std)
};
TORCH_MODULE(InHandNet);

// The hand model a factorized model may be built on: a forward model over the
// layout's hand part. MyoHand: 15 fingertips, 39 muscles, trained in the in-hand
// scene's palm-up pose with the in-hand step length. XHAND: 12 joint positions,
// 12 joint targets, the sequential (10 Hz) step. Anything else: modex::Error
// naming the mismatch.
void checkInHandHandModel(const InternalModel& hand_model, int frames_per_step, const std::string& where,
                          const std::string& hand = "myohand");

struct InHandTrainConfig {
  int epochs = 30;           // per call (one iteration of the online loop)
  int batch_size = 64;
  double learning_rate = 1e-4;
  int horizon = 10;          // pddm: 1
  double discount = 0.95;    // the paper; the authors' code 0.98
  double weight_decay = 0;   // the authors: 1e-6 for the monolithic model
  double validation_fraction = 0.1;
  std::uint64_t seed = 0;
  int threads = 1;
  bool residual = true;      // a fresh model's net predicts the change of the state (InHandModelInfo::residual)
  bool velocity_input = false;  // a fresh model's net sees the previous step's change (InHandModelInfo::velocity_input)
  // The loss's weight on the object's dimensions (position and orientation), the hand's
  // being 1: the cost sees only the object, while 15 of the 21 dims are fingertips
  // (an option beyond the paper, which weighs all alike).
  double object_weight = 1.0;
  void validate() const;
};

// The paper's and the authors' settings for a method: ours / end2end /
// pddm_msl horizon 10, pddm 1; external [512, 512]; monolithic [512, 512, 512]
// ([512, 512] on target2, as the authors' configs).
InHandTrainConfig defaultInHandTrainConfig(InHandMethod method);
std::vector<int> defaultInHandHidden(InHandMethod method, const std::string& task);

struct InHandTrainReport {
  int epochs = 0;
  double train_loss = 0, validation_loss = 0;
  // (position and orientation in the layout's units: MyoHand metres and the unit axis,
  // XHAND image fractions and (cos, sin) yaw)
  double validation_object_mae_m = 0;  // one-step |object position error|, mean over held-out pairs
  double validation_axis_mae = 0;      // one-step |object orientation error|, mean over held-out pairs
  // The same for "nothing moves" (next = current): what a model must beat to know anything.
  double static_object_mae_m = 0, static_axis_mae = 0;
  // Open loop over the planner's horizon (7 steps, on its own predictions), at its last step.
  double validation_axis_mae_h7 = 0, static_axis_mae_h7 = 0;
  long train_windows = 0, validation_windows = 0;
  double seconds = 0;
  bool stopped = false;  // the callback asked to stop before config.epochs
};

// Called after each epoch (1-based) with the epoch's mean training loss;
// returning false stops the training after that epoch.
using InHandEpochCallback = std::function<bool(int epoch, int epochs, double train_loss, double elapsed_s)>;

// A model being learned online: the network and Adam's state persist between
// train() calls (warm start), and both are saved in checkpoints.
class InHandLearner {
 public:
  // A fresh model; `hand_model` is required for the factorized methods. `hand`
  // picks the state layout (inhand_layout.h): myohand (the simulated tasks, 5
  // frames a step) or xhand (the real-world rotation, 50 frames).
  InHandLearner(InHandMethod method, const std::string& task, const std::vector<int>& hidden,
                const InternalModel* hand_model, const InHandTrainConfig& config, int frames_per_step = 5,
                const std::string& hand = "myohand");
  // Back from a checkpoint written by save(); modex::Error if it is not one.
  static InHandLearner restore(const std::string& checkpoint_path);

  // Trains config.epochs epochs on `data` (all of it so far). The first call
  // fixes the normaliser from these data (later calls keep it, so the warm-started
  // net's inputs keep their meaning) unless `renormalise`, the authors' choice.
  // In-hand data only: a reach data set or other dims are refused.
  InHandTrainReport train(const TransitionSet& data, bool renormalise = false,
                          const InHandEpochCallback& on_epoch = nullptr);

  const InHandModelInfo& info() const { return info_; }
  InHandNet& net() { return net_; }
  const InHandTrainConfig& config() const { return config_; }
  void save(const std::string& checkpoint_path);  // net, Adam, info; atomic
  void saveModel(const std::string& model_path);  // the model file the planner loads
  long trainCalls() const { return calls_; }

 private:
  InHandLearner() = default;
  void makeOptimizer();
  InHandModelInfo info_;
  InHandTrainConfig config_;
  InHandNet net_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  long calls_ = 0;
};

// A loaded in-hand model.
struct LearnedInHandModel {
  InHandModelInfo info;
  InHandNet net{nullptr};
  torch::Tensor normalise(const torch::Tensor& s) const;
  torch::Tensor denormalise(const torch::Tensor& s_n) const;
  // states [N, state_dim], actions [N, action_dim] ([-1, 1]) -> next states [N, state_dim];
  // previous_states (a velocity-input model: the states one step before; undefined: at rest)
  torch::Tensor predictNext(const torch::Tensor& states, const torch::Tensor& actions,
                            const torch::Tensor& previous_states = torch::Tensor());
};
// Throws modex::Error naming the problem (missing, corrupt, not an in-hand model, another version).
LearnedInHandModel loadLearnedInHandModel(const std::string& path);

// Checks a transition set is in-hand data of a hand with a layout (MyoHand 21 + 39,
// XHAND 16 + 12) and, when `hand` is given, of that hand; modex::Error naming the mismatch.
void checkInHandData(const TransitionSet& data, const std::string& what, const std::string& hand = "");

// The discounted multi-step loss of a window batch through `net` (exposed for tests):
// s0_n [B, S], actions [B, H, A], targets_n [B, H, S]; velocity0_n [B, S] the change
// into s0 (a velocity-input net; then each step's is its own prediction's change);
// dim_weights [S] weigh each dimension's squared error (undefined: all 1).
torch::Tensor inhandMultiStepLoss(InHandNet& net, const torch::Tensor& s0_n, const torch::Tensor& actions,
                                  const torch::Tensor& targets_n, double discount,
                                  const torch::Tensor& velocity0_n = torch::Tensor(),
                                  const torch::Tensor& dim_weights = torch::Tensor());

}  // namespace modex::learn

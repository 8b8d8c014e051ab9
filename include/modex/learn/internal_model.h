// The neural internal model: an MLP forward model s' = f(s, a) and an inverse
// model a = g(s, s_T), with the normaliser, sigma and provenance they were
// trained with, in self-describing model files.
#pragma once
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"

namespace modex::learn {

enum class ModelKind { kForward, kInverse };
ModelKind parseModelKind(const std::string& name);  // "forward" | "inverse"
std::string modelKindName(ModelKind kind);

// Plain MLP: Linear + ReLU between layers, no output activation.
struct MlpImpl : torch::nn::Module {
  MlpImpl(int inputs, const std::vector<int>& hidden, int outputs);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::ModuleList layers;
};
TORCH_MODULE(Mlp);

constexpr int kModelFormatVersion = 1;

// Everything a model file says about itself.
struct ModelInfo {
  ModelKind kind = ModelKind::kForward;
  std::string hand;
  Setting setting = Setting::kSequential;
  int state_dim = 0;
  int action_dim = 0;
  std::vector<int> hidden;
  std::vector<float> state_mean, state_std;  // per state dimension, metres
  std::vector<float> sigma;                  // inverse: E|a - g(s, s')| per action, held-out data
  nlohmann::json training;                   // the training configuration and results
  nlohmann::json provenance;                 // the data it saw

  int inputs() const { return kind == ModelKind::kForward ? state_dim + action_dim : 2 * state_dim; }
  int outputs() const { return kind == ModelKind::kForward ? state_dim : action_dim; }
  nlohmann::json toJson() const;
  static ModelInfo fromJson(const nlohmann::json& j, const std::string& where);
};

// A loaded model: its info and its network, with the normaliser applied.
class InternalModel {
 public:
  InternalModel(ModelInfo info, Mlp net);
  const ModelInfo& info() const { return info_; }
  Mlp& net() { return net_; }

  // Forward model: states [N, S] and actions [N, A] (float, metres) -> next states [N, S].
  torch::Tensor predictNext(const torch::Tensor& states, const torch::Tensor& actions);
  // In normalised state space, for rollouts that stay normalised.
  torch::Tensor predictNextNormalised(const torch::Tensor& states_n, const torch::Tensor& actions);
  // Inverse model: states and targets [N, S] -> actions [N, A] (clamped to [-1, 1]).
  torch::Tensor predictAction(const torch::Tensor& states, const torch::Tensor& targets);

  torch::Tensor normalise(const torch::Tensor& states) const { return (states - mean_) / std_; }
  torch::Tensor denormalise(const torch::Tensor& states_n) const { return states_n * std_ + mean_; }

  // Throws modex::Error unless this is a `kind` model for this hand with its dims.
  void checkFor(const HandDescription& hand, ModelKind kind, const std::string& where) const;

 private:
  ModelInfo info_;
  Mlp net_;
  torch::Tensor mean_, std_;
};

// Atomic: written to a temporary file beside `path`, synced, then renamed,
// so a crash never leaves a broken file under `path`.
void saveModel(const std::string& path, const ModelInfo& info, Mlp& net);
// Throws modex::Error naming the problem: missing, truncated, corrupt, another format version.
InternalModel loadModel(const std::string& path);

// The container both model files and training checkpoints use:
// "MODEXMDL" | u32 version | u64 json bytes | json | u64 blob bytes | blob | u32 CRC-32 of all before.
void writeContainer(const std::string& path, const nlohmann::json& header, const std::string& blob);
void readContainer(const std::string& path, nlohmann::json* header, std::string* blob);

}  // namespace modex::learn

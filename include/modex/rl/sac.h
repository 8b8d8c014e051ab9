// Soft Actor-Critic (Haarnoja et al. 2018) on libtorch: the paper's model-free
// baseline, with Stable-Baselines3's defaults (the authors' library).
//
// ROS-free. The agent knows nothing of hands: it sees an RlEnv (rl/env.h).
// Squashed-Gaussian actor, twin critics with Polyak-averaged targets,
// automatic entropy tuning (target entropy -|A|), a uniform replay buffer, one
// gradient step per environment step after `learning_starts` uniform random
// actions. Actions live in [-1, 1]^A.
#pragma once
#include <torch/torch.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "modex/learn/internal_model.h"

namespace modex::rl {

struct SacConfig {
  std::vector<int> hidden = {256, 256};  // actor and each critic
  double learning_rate = 3e-4;           // actor, critics and the entropy coefficient
  int batch_size = 256;
  double tau = 0.005;    // Polyak factor of the target critics
  double gamma = 0.99;
  long buffer_size = 1000000;
  long learning_starts = 100;  // uniform random actions, no update, before this many steps
  double initial_entropy_coef = 1.0;
  double target_entropy = 0;  // 0: -action_dim (SB3's "auto")
  nlohmann::json toJson() const;
  static SacConfig fromJson(const nlohmann::json& j);
};

// Fixed-capacity ring buffer of transitions (float32, observations as given).
class ReplayBuffer {
 public:
  ReplayBuffer(long capacity, int observation_dim, int action_dim);
  void add(const float* observation, const float* action, float reward, const float* next_observation,
           bool terminal);
  long size() const { return size_; }
  long capacity() const { return capacity_; }
  int observationDim() const { return obs_dim_; }
  int actionDim() const { return act_dim_; }
  struct Batch {
    torch::Tensor observations, actions, rewards, next_observations, terminals;  // [B, .], rewards/terminals [B, 1]
  };
  Batch sample(int batch_size, std::mt19937_64& rng) const;
  // A compact binary form for checkpoints (only the filled part).
  std::string serialise() const;
  void deserialise(const std::string& bytes, const std::string& where);

 private:
  long capacity_, size_ = 0, next_ = 0;
  int obs_dim_, act_dim_;
  std::vector<float> obs_, act_, rew_, next_obs_, term_;
};

// The actor: a trunk, then a mean and a log standard deviation per action.
struct SquashedGaussianActorImpl : torch::nn::Module {
  SquashedGaussianActorImpl(int observation_dim, int action_dim, const std::vector<int>& hidden);
  // A reparameterised sample, tanh-squashed, and its log-probability [B, 1].
  std::pair<torch::Tensor, torch::Tensor> sample(const torch::Tensor& observations);
  torch::Tensor deterministic(const torch::Tensor& observations);  // tanh(mean)
  learn::Mlp trunk{nullptr};  // observation -> hidden -> 2 A (mean, log std)
  int action_dim;
};
TORCH_MODULE(SquashedGaussianActor);

struct SacUpdateStats {
  double critic_loss = 0, actor_loss = 0, entropy_coef = 0, entropy_loss = 0, mean_q = 0;
};

// The critics' regression target: r + (1 - terminal) gamma (min(Q1', Q2') - alpha log pi(a'|s')),
// [B, 1] each, with a' drawn from the policy at s'.
torch::Tensor softCriticTarget(const torch::Tensor& rewards, const torch::Tensor& terminals,
                               const torch::Tensor& next_q1, const torch::Tensor& next_q2,
                               const torch::Tensor& next_log_prob, const torch::Tensor& alpha, double gamma);

class SacAgent {
 public:
  SacAgent(int observation_dim, int action_dim, const SacConfig& config, std::uint64_t seed);
  int observationDim() const { return obs_dim_; }
  int actionDim() const { return act_dim_; }
  const SacConfig& config() const { return config_; }

  // Acting (no gradient). A stochastic action for exploration, or the mean's.
  std::vector<float> act(const std::vector<float>& observation, bool deterministic);
  std::vector<float> randomAction();  // uniform in [-1, 1]^A, for the first steps

  // Record one transition; when past learning_starts, one gradient step.
  // `terminal` means the episode ended in a state with no future (success),
  // not a time limit: time limits bootstrap.
  void observe(const std::vector<float>& observation, const std::vector<float>& action, float reward,
               const std::vector<float>& next_observation, bool terminal);
  SacUpdateStats update();  // one gradient step on a batch (needs a filled buffer)
  long steps() const { return steps_; }           // transitions observed
  long updates() const { return updates_; }
  const SacUpdateStats& lastUpdate() const { return last_; }
  double entropyCoef() const;
  const ReplayBuffer& buffer() const { return buffer_; }
  SquashedGaussianActor& actor() { return actor_; }
  learn::Mlp& critic(int i) { return i == 0 ? q1_ : q2_; }
  learn::Mlp& targetCritic(int i) { return i == 0 ? q1_target_ : q2_target_; }

  // Everything needed to continue: networks, targets, three Adam states, the
  // entropy coefficient, counters, the replay buffer and the sampling stream.
  void saveCheckpoint(const std::string& path, const nlohmann::json& extra) const;
  // Throws modex::Error naming the file and the mismatch (dims, config). Returns `extra`.
  nlohmann::json loadCheckpoint(const std::string& path);

 private:
  int obs_dim_, act_dim_;
  SacConfig config_;
  SquashedGaussianActor actor_{nullptr};
  learn::Mlp q1_{nullptr}, q2_{nullptr}, q1_target_{nullptr}, q2_target_{nullptr};
  torch::Tensor log_alpha_;
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_, alpha_opt_;
  ReplayBuffer buffer_;
  std::mt19937_64 rng_;
  long steps_ = 0, updates_ = 0;
  SacUpdateStats last_;
  double target_entropy_;
};

}  // namespace modex::rl

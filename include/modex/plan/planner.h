// Planning with the internal model, behind three small interfaces:
//   Dynamics  - batched rollouts: a start state and N action sequences -> N trajectories
//   Cost      - batched: trajectories (and actions) -> one cost per sample
//   Optimizer - CEM (with an optional prior: the inverse model, which is
//               bidirectional planning), random shooting, batch gradient descent.
// All tensors are float32 on the CPU; states in metres, actions in [-1, 1].
#pragma once
#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"
#include "modex/learn/internal_model.h"
#include "modex/plan/dense_stack.h"

namespace modex::plan {

// The methods, named the same everywhere (CLI, services, results).
enum class Method { kModex, kFmCem, kFmRs, kFmBgd, kSimCem };
Method parseMethod(const std::string& name);  // modex | fm_cem | fm_rs | fm_bgd | sim_cem
std::string methodName(Method m);
const std::vector<std::string>& methodNames();

// ---------------------------------------------------------------- dynamics
class Dynamics {
 public:
  virtual ~Dynamics() = default;
  virtual int stateDim() const = 0;
  virtual int actionDim() const = 0;
  // start [S]; actions [N, H, A] -> trajectory [N, H, S] (the states after each action).
  virtual void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) = 0;
  // Differentiable rollout for gradient methods (autograd on); default: not supported.
  virtual torch::Tensor rolloutDifferentiable(const torch::Tensor& start, const torch::Tensor& actions);
};

// The learned forward model, rolled out in normalised space with
// preallocated buffers and no autograd. threads > 1 cuts the sample batch into
// that many parts, each rolled out on its own thread with its own buffers and one
// GEMM stream (pin torch and OpenBLAS to one thread then: pinMathThreads(1)).
// The trajectories are the same at any thread count, to float rounding.
class LearnedDynamics : public Dynamics {
 public:
  explicit LearnedDynamics(std::shared_ptr<learn::InternalModel> forward_model, int threads = 1);
  int stateDim() const override { return model_->info().state_dim; }
  int actionDim() const override { return model_->info().action_dim; }
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) override;
  torch::Tensor rolloutDifferentiable(const torch::Tensor& start, const torch::Tensor& actions) override;
  double flopsPerStep() const;  // multiply-adds x 2 for one sample and one step
  int threads() const { return pool_->threads(); }

 private:
  struct Workspace {
    DenseStack net;
    torch::Tensor state_n;  // [rows, S], grown as needed
  };
  void rolloutPart(Workspace& w, const torch::Tensor& start_n, const torch::Tensor& actions, torch::Tensor traj);
  std::shared_ptr<learn::InternalModel> model_;
  std::vector<Workspace> workspaces_;  // one per thread
  std::unique_ptr<PartPool> pool_;
  torch::Tensor mean_, std_;
};

// ---------------------------------------------------------------- costs
class Cost {
 public:
  virtual ~Cost() = default;
  // trajectory [N, H, S], actions [N, H, A] -> costs [N]
  virtual torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) = 0;
};

// The reach cost: sum_t gamma^t || s_t - s_T || over the concatenated fingertip vector.
class ReachCost : public Cost {
 public:
  ReachCost(torch::Tensor target, double gamma = 0.95);
  torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) override;
  const torch::Tensor& target() const { return target_; }

 private:
  torch::Tensor target_;
  double gamma_;
  torch::Tensor diff_, dist_, weights_;  // kept between calls of the same batch size
};

// ---------------------------------------------------------------- optimisers
struct PlannerConfig {
  int horizon = 3;          // T0
  int iterations = 3;       // N_cem
  int samples = 600;        // N_s
  int elites = 20;
  double beta = 0.2;        // moving average: new = beta * old + (1 - beta) * elites
  double epsilon = 1e-2;    // stop when the largest variance falls below this
  double initial_variance = 1.0;       // fm_cem; modex without sigma uses the hand's constant
  double prior_variance_fallback = 0.4;
  bool warm_start = true;
  // CEM's plan: the final mean unless a sample was predicted to do better (false),
  // or always the final mean, as the authors' in-hand CEM (true: less exploitation
  // of a learned model's errors by one lucky sample).
  bool execute_mean = false;
  int rs_samples = 50000;   // fm_rs
  int bgd_batch = 32;       // fm_bgd
  int bgd_steps = 100;
  double bgd_learning_rate = 1e-2;
  std::uint64_t seed = 0;
  // Threads for the rollouts of the learned model (and sim_cem's simulators): the
  // sample batch is split across them, one GEMM stream each. Plans are the same at
  // any count (to float rounding). The CLI and planner_node default to all cores.
  int threads = 1;

  // The paper's Table 2 for a setting, and the authors' per-hand fallback variance.
  static PlannerConfig defaults(Setting setting, const std::string& hand = "");
  void validate(Method method) const;  // throws modex::Error naming the field
};

// An initial distribution over action sequences, from the inverse model.
struct Prior {
  torch::Tensor mean;      // [H, A]
  torch::Tensor variance;  // [H, A]
};

struct PlanResult {
  torch::Tensor actions;     // [H, A], the plan
  torch::Tensor predicted;   // [H, S], its predicted fingertips
  double cost = 0;
  long samples_used = 0;     // rollouts evaluated (samples x iterations)
  int iterations = 0;
  double compute_ms = 0;
};

class Optimizer {
 public:
  virtual ~Optimizer() = default;
  virtual PlanResult plan(const torch::Tensor& start, Dynamics& dynamics, Cost& cost, const Prior* prior) = 0;
  // Between MPC steps: keep what is useful of the last solution.
  virtual void shift() {}
  virtual void resetMemory() {}
  // A fresh random stream: an episode seeded on its own plans the same whatever ran before it.
  virtual void reseed(std::uint64_t /*seed*/) {}
};

class CemOptimizer : public Optimizer {
 public:
  explicit CemOptimizer(PlannerConfig config);
  PlanResult plan(const torch::Tensor& start, Dynamics& dynamics, Cost& cost, const Prior* prior) override;
  void reseed(std::uint64_t seed) override;
  void shift() override;
  void resetMemory() override { mean_ = torch::Tensor(); }

 private:
  PlannerConfig cfg_;
  torch::Generator gen_;
  torch::Tensor mean_, var_;  // warm start
  // preallocated for the iterations: no allocation of the sample batch's size in the loop
  torch::Tensor samples_, trajectory_, noise_, bound_, elites_, elite_mean_, elite_var_, top_costs_, top_index_;
};

class RandomShooting : public Optimizer {
 public:
  explicit RandomShooting(PlannerConfig config);
  PlanResult plan(const torch::Tensor& start, Dynamics& dynamics, Cost& cost, const Prior* prior) override;
  void reseed(std::uint64_t seed) override;

 private:
  PlannerConfig cfg_;
  torch::Generator gen_;
  torch::Tensor samples_, trajectory_;
};

class BatchGradientDescent : public Optimizer {
 public:
  explicit BatchGradientDescent(PlannerConfig config);
  PlanResult plan(const torch::Tensor& start, Dynamics& dynamics, Cost& cost, const Prior* prior) override;
  void reseed(std::uint64_t seed) override;

 private:
  PlannerConfig cfg_;
  torch::Generator gen_;
};

std::unique_ptr<Optimizer> makeOptimizer(Method method, const PlannerConfig& config);

// The inverse model's proposal g(s, s_T), repeated over the horizon, with a
// variance from its sigma (sigma = E|a - g| is a mean absolute deviation: the
// Gaussian with that MAD has std sigma * sqrt(pi / 2)); without sigma, `fallback`.
Prior inversePrior(learn::InternalModel& inverse, const torch::Tensor& state, const torch::Tensor& target,
                   int horizon, double fallback_variance);

// Mean over fingertips of each fingertip's distance to its target (metres): the reach error.
double meanFingertipDistance(const torch::Tensor& state, const torch::Tensor& target);
// The authors' reach error: the norm of the whole concatenated error vector / 5.
double authorsReachError(const torch::Tensor& state, const torch::Tensor& target);

}  // namespace modex::plan

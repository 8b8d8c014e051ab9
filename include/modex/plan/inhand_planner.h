// Planning for in-hand reorientation: the learned in-hand model as batched
// Dynamics (its layers run as preallocated GEMMs, the normalisers folded into
// them), the in-hand cost, and an MPC controller that plans with CEM.
#pragma once
#include <memory>

#include "modex/core/inhand.h"
#include "modex/core/object_scene.h"
#include "modex/core/rotation_task.h"
#include "modex/learn/inhand_model.h"
#include "modex/plan/planner.h"

namespace modex::plan {

// DenseStack (the layers as preallocated GEMMs) and PartPool (the batch split
// across threads) are shared with the reach planner: dense_stack.h, parallel.h.
class InHandDynamics : public Dynamics {
 public:
  // threads > 1 splits the sample batch into that many parts, each rolled out on
  // its own thread with its own GEMM stream (set OpenBLAS to one thread then).
  // Any hand's in-hand model (the state layout is the model's: MyoHand 21, XHAND 16).
  explicit InHandDynamics(std::shared_ptr<learn::LearnedInHandModel> model, int threads = 1);
  int stateDim() const override { return model_->info.state_dim; }
  int actionDim() const override { return model_->info.action_dim; }
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) override;
  double flopsPerStep() const;  // one sample, one step, both networks
  const learn::LearnedInHandModel& model() const { return *model_; }
  // A velocity-input model: the state's change over the step before the rollouts'
  // start (raw units; zero at an episode's first step), until set again.
  bool velocityInput() const { return velocity_input_; }
  void setStartVelocity(const Eigen::VectorXd& change);
  const torch::Tensor& startVelocityNormalised() const { return start_velocity_n_; }

 private:
  struct Workspace {
    DenseStack hand, external;
    torch::Tensor state_n, previous_n, velocity_n;
  };
  void rolloutPart(Workspace& w, const torch::Tensor& start_n, const torch::Tensor& actions, torch::Tensor traj);

  std::shared_ptr<learn::LearnedInHandModel> model_;
  bool factorized_ = false, residual_ = false, velocity_input_ = false;  // as the net (learn::InHandNetImpl)
  torch::Tensor start_velocity_n_;  // [1, S]
  int state_dim_ = 0, hand_dim_ = 0;
  std::vector<Workspace> workspaces_;  // one per thread
  std::unique_ptr<PartPool> pool_;
  torch::Tensor mean_, std_;
};

// SIM+CEM for in-hand: the simulator itself as the model, an upper bound on what
// the planner and cost can do with a perfect model. Every rollout starts from the
// live episode's full mjData (hand, object, activations); one mjData per thread.
class InHandSimDynamics : public Dynamics {
 public:
  InHandSimDynamics(const InHandEnv* env, int threads = 1);
  ~InHandSimDynamics() override;
  int stateDim() const override { return kInHandStateDim; }
  int actionDim() const override { return env_->actionDim(); }
  // `start` is ignored: the rollouts start from the episode's simulator state.
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) override;

 private:
  const InHandEnv* env_;
  const mjModel* bound_ = nullptr;   // the variant the workers' data belong to (a reset may change it)
  std::vector<mjData*> workers_;
};

// SIM+CEM for the XHAND rotation: the scene itself as the model (what the planner
// and the rotation cost can do with a perfect one; a diagnostic, not the real loop,
// which sees only the tracker). Rollouts start from the scene's live mjData, one
// mjData per thread; the 16-d states are the joints and the tracker's quantities
// computed from the true pose: yaw = the object's turn about its own z since
// `start` (plus start_yaw), u, v = 0.5 + its world x, y shift since then in image
// fractions of the default camera (f 615 px at 0.40 m: 2.40 widths, 3.20 heights a metre).
class RotationSimDynamics : public Dynamics {
 public:
  RotationSimDynamics(const ObjectScene* scene, int frames_per_step = 50, int threads = 1);
  ~RotationSimDynamics() override;
  int stateDim() const override { return kRotationStateDim; }
  int actionDim() const override { return scene_->actionDim(); }
  // The reference the states are measured from (the episode's start pose).
  void setStart(const Eigen::Isometry3d& start_pose, double start_yaw = 0) { start_ = start_pose; start_yaw_ = start_yaw; }
  // A rollout step after which the camera at `eye` could not see the tag
  // (ObjectScene::tagInSight) reports the object out of the image (u = v = 10): the
  // rotation cost's drop term then counts it as lost, as the real loop would be. Off by
  // default; the question it answers: is there a rotation that keeps the tag in view?
  void keepTagInSight(const Eigen::Vector3d& eye) { tag_eye_ = eye; keep_tag_ = true; }
  Eigen::VectorXd stateOf(const mjData* d) const;
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* trajectory) override;

 private:
  const ObjectScene* scene_;
  int frames_;
  Eigen::Isometry3d start_ = Eigen::Isometry3d::Identity();
  double start_yaw_ = 0;
  bool keep_tag_ = false;
  Eigen::Vector3d tag_eye_ = Eigen::Vector3d::Zero();
  std::vector<mjData*> workers_;
};

// Smooth plans: each action (joint targets in [-1, 1]) at most `max_change` from the one
// before it. The CEM searches the steps' changes u in [-1, 1] and the rollouts see
// a_t = clamp(a_{t-1} + max_change * u_t, -1, 1), a_{-1} the last action executed. Why: a
// model trained on smooth exploration (~rotate_explore walk: targets move at most 0.25 a
// step) is wrong about the jumps an unconstrained plan makes, and the planner exploits it;
// a plan of the same kind as the data stays where the model was trained (docs/real_inhand.md).
class RateLimitedActions : public Dynamics {
 public:
  RateLimitedActions(std::unique_ptr<Dynamics> inner, double max_change);  // max_change in (0, 2]
  int stateDim() const override { return inner_->stateDim(); }
  int actionDim() const override { return inner_->actionDim(); }
  // The action the plans start from (zero: the rest pose, where an episode starts).
  void setPrevious(const Eigen::VectorXd& action);
  // Changes [N, H, A] or [H, A] -> the actions they make from the previous action.
  torch::Tensor actionsOf(const torch::Tensor& changes) const;
  void rollout(const torch::Tensor& start, const torch::Tensor& changes, torch::Tensor* trajectory) override;
  std::unique_ptr<Dynamics> release() { return std::move(inner_); }  // the planner's own dynamics back
  double maxChange() const { return max_change_; }

 private:
  std::unique_ptr<Dynamics> inner_;
  double max_change_;
  torch::Tensor previous_;  // [A], float
};

// The in-hand cost over a predicted trajectory: sum_t gamma^t [w_p |pos_t - goal_pos|
// - w_r cos(axis_t, goal_axis) + w_d 1(|pos_t - goal_pos| > drop distance)], the
// negative of the paper's reward. The authors' planner drops the position term
// (position_weight 0) and discounts by 0.98.
struct InHandCostConfig {
  double gamma = 0.98;
  double position_weight = 1.0, orientation_weight = 1.0, drop_weight = 5.0;
  double drop_distance_m = 0.075;
  static InHandCostConfig authors() { InHandCostConfig c; c.position_weight = 0; return c; }
};

class InHandCost : public Cost {
 public:
  InHandCost(const Eigen::Vector3d& goal_position, const Eigen::Vector3d& goal_axis, InHandCostConfig config = {});
  torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) override;

 private:
  torch::Tensor goal_pos_, goal_axis_;
  InHandCostConfig cfg_;
};

// The XHAND rotation's cost (RotationCostConfig, rotation_task.h) over predicted
// 16-d rotation states: turn the yaw to the goal, keep the object where it was
// in the image (uv_0, the state planned from), never push it out.
class RotationCost : public Cost {
 public:
  RotationCost(double goal_yaw, double start_u, double start_v, RotationCostConfig config = {});
  torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) override;

 private:
  torch::Tensor goal_cs_, start_uv_;
  RotationCostConfig cfg_;
};

// The paper's in-hand planner: CEM, horizon 7, 1,000 samples, 20 elites, 3
// iterations, beta 0.2, every step from mean 0 and variance 1 (the authors'),
// no epsilon stop; the first action of the plan is executed.
PlannerConfig inhandPlannerConfig();

class InHandMpc {
 public:
  InHandMpc(std::shared_ptr<learn::LearnedInHandModel> model, PlannerConfig config = inhandPlannerConfig(),
            InHandCostConfig cost = {}, int threads = 1);
  // Any in-hand dynamics (InHandSimDynamics: SIM+CEM).
  InHandMpc(std::unique_ptr<Dynamics> dynamics, PlannerConfig config = inhandPlannerConfig(),
            InHandCostConfig cost = {});
  // The action for the current state and goal; modex::Error for a wrong-sized or non-finite state.
  Eigen::VectorXd act(const Eigen::VectorXd& state, const Eigen::Vector3d& goal_position,
                      const Eigen::Vector3d& goal_axis, PlanResult* result = nullptr);
  // Any cost over the dynamics' states (the XHAND's RotationCost); modex::Error for a
  // wrong-sized or non-finite state.
  Eigen::VectorXd act(const Eigen::VectorXd& state, Cost& cost, PlanResult* result = nullptr);
  // Both start a new episode: the CEM's memory and the previous state (a velocity-input
  // model's input: the change between two calls of act()) are forgotten.
  void reseed(std::uint64_t seed);
  void resetEpisode();
  // After steps it did not plan (held: a lost tag), the last state it saw is not the one
  // before the next: its change would span several steps, so it is forgotten (zero, as
  // the training data's first step after a gap).
  void forgetPreviousState() { previous_state_.resize(0); }
  // Smooth plans from now on (RateLimitedActions): each executed action at most
  // max_change from the last (zero at an episode's start); modex::Error outside (0, 2].
  void limitActionChange(double max_change);
  double maxActionChange() const { return limiter_ ? limiter_->maxChange() : 0; }
  // The learned model's dynamics; modex::Error for SIM+CEM's.
  InHandDynamics& dynamics();
  const PlannerConfig& config() const { return cfg_; }

 private:
  PlannerConfig cfg_;
  InHandCostConfig cost_cfg_;
  std::unique_ptr<Dynamics> dynamics_;  // what the CEM plans through (a RateLimitedActions around the model when limited)
  InHandDynamics* learned_ = nullptr;
  RateLimitedActions* limiter_ = nullptr;
  std::unique_ptr<CemOptimizer> cem_;
  Eigen::VectorXd previous_state_;  // the state of the last act() in this episode (empty: none yet)
};

}  // namespace modex::plan

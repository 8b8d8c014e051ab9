#include "modex/plan/inhand_planner.h"

#include "modex/core/rotation_data.h"

#include <cmath>
#include <thread>

#include "modex/core/error.h"

namespace modex::plan {

// ---------------------------------------------------------------- dynamics
InHandDynamics::InHandDynamics(std::shared_ptr<learn::LearnedInHandModel> model, int threads)
    : model_(std::move(model)) {
  if (threads < 1) throw Error("in-hand dynamics: threads must be >= 1");
  torch::NoGradGuard no_grad;
  auto& net = *model_->net;
  factorized_ = net.factorized;
  residual_ = net.residual;
  velocity_input_ = net.velocity_input;
  state_dim_ = model_->info.state_dim;
  start_velocity_n_ = torch::zeros({1, state_dim_});
  hand_dim_ = model_->info.layout().hand_dim;
  mean_ = torch::tensor(model_->info.state_mean);
  std_ = torch::tensor(model_->info.state_std);
  const int64_t a = model_->info.action_dim;
  Workspace w;
  if (factorized_) {
    // the hand model's normaliser folded into its first and last layers
    w.hand = DenseStack(net.hand, {hand_dim_, a});
    w.hand.foldInputAffine(0, net.to_hand_scale, net.to_hand_shift);
    w.hand.foldOutputAffine(net.from_hand_scale, net.from_hand_shift);
    w.external = velocity_input_ ? DenseStack(net.external, {hand_dim_, state_dim_ - hand_dim_, state_dim_})
                                 : DenseStack(net.external, {hand_dim_, state_dim_ - hand_dim_});
  } else {
    w.external = velocity_input_ ? DenseStack(net.external, {state_dim_, a, state_dim_})
                                 : DenseStack(net.external, {state_dim_, a});
  }
  // the velocity input's scale folded in: the rollouts pass the normalised change
  if (velocity_input_) w.external.foldInputAffine(2, net.velocity_scale, torch::zeros({state_dim_}));
  for (int t = 0; t < threads; ++t) {
    workspaces_.push_back({factorized_ ? w.hand.workspace() : DenseStack(), w.external.workspace(), torch::Tensor()});
  }
  pool_ = std::make_unique<PartPool>(threads);
}

void InHandDynamics::setStartVelocity(const Eigen::VectorXd& change) {
  if (change.size() != state_dim_ || !change.allFinite()) {
    throw Error("in-hand dynamics: the start velocity has " + std::to_string(change.size()) +
                " values or a non-finite one, expected " + std::to_string(state_dim_) + " finite ones");
  }
  const Eigen::VectorXf c = change.cast<float>();
  start_velocity_n_ = (torch::from_blob(const_cast<float*>(c.data()), {1, state_dim_}) / std_).clone();
}

double InHandDynamics::flopsPerStep() const {
  const Workspace& w = workspaces_.front();
  return w.external.flopsPerRow() + (factorized_ ? w.hand.flopsPerRow() : 0.0);
}

void InHandDynamics::rolloutPart(Workspace& w, const torch::Tensor& start_n, const torch::Tensor& actions,
                                 torch::Tensor traj) {
  const int64_t n = actions.size(0), h = actions.size(1), hd = hand_dim_;
  if (!w.state_n.defined() || w.state_n.size(0) < n) w.state_n = torch::empty({n, state_dim_});
  const torch::Tensor state = w.state_n.narrow(0, 0, n);  // grown, never shrunk: no allocation per call
  state.copy_(start_n.expand({n, state_dim_}));
  torch::Tensor previous, velocity;
  if (velocity_input_) {
    if (!w.velocity_n.defined() || w.velocity_n.size(0) < n) {
      w.velocity_n = torch::empty({n, state_dim_});
      w.previous_n = torch::empty({n, state_dim_});
    }
    velocity = w.velocity_n.narrow(0, 0, n);
    previous = w.previous_n.narrow(0, 0, n);
    velocity.copy_(start_velocity_n_.expand({n, state_dim_}));
  }
  for (int64_t t = 0; t < h; ++t) {
    const torch::Tensor a = actions.select(1, t);
    const torch::Tensor* out;
    if (velocity_input_) previous.copy_(state);
    if (factorized_) {
      const torch::Tensor& hand_next = w.hand.run({state.slice(1, 0, hd), a});
      out = velocity_input_ ? &w.external.run({hand_next, state.slice(1, hd), velocity})
                            : &w.external.run({hand_next, state.slice(1, hd)});
      if (residual_) state.slice(1, 0, hd).copy_(hand_next);  // the change is to [predicted hand, object]
    } else {
      out = velocity_input_ ? &w.external.run({state, a, velocity}) : &w.external.run({state, a});
    }
    if (residual_) {
      state.add_(*out);
    } else {
      state.copy_(*out);
    }
    if (velocity_input_) torch::sub_out(velocity, state, previous);
    torch::Tensor step = traj.select(1, t);
    torch::addcmul_out(step, mean_, state, std_);  // denormalised: state * std + mean
  }
}

void InHandDynamics::rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* traj) {
  torch::NoGradGuard no_grad;
  const int64_t n = actions.size(0), h = actions.size(1);
  if (!traj->defined() || traj->size(0) != n || traj->size(1) != h) *traj = torch::empty({n, h, state_dim_});
  const torch::Tensor start_n = (start.reshape({1, -1}) - mean_) / std_;
  torch::Tensor& out = *traj;
  pool_->run(n, [&](int part, int64_t lo, int64_t hi) {
    torch::NoGradGuard guard;  // grad mode is per thread
    rolloutPart(workspaces_[part], start_n, actions.slice(0, lo, hi), out.slice(0, lo, hi));
  });
}

// ---------------------------------------------------------------- cost
InHandCost::InHandCost(const Eigen::Vector3d& goal_position, const Eigen::Vector3d& goal_axis,
                       InHandCostConfig config)
    : cfg_(config) {
  const Eigen::Vector3d axis = goal_axis.normalized();
  goal_pos_ = torch::tensor({static_cast<float>(goal_position.x()), static_cast<float>(goal_position.y()),
                             static_cast<float>(goal_position.z())});
  goal_axis_ = torch::tensor({static_cast<float>(axis.x()), static_cast<float>(axis.y()), static_cast<float>(axis.z())});
}

torch::Tensor InHandCost::evaluate(const torch::Tensor& traj, const torch::Tensor&) {
  const int64_t h = traj.size(1);
  const torch::Tensor pos = traj.slice(2, kInHandObjectPos, kInHandObjectPos + 3);
  const torch::Tensor axis = traj.slice(2, kInHandObjectAxis, kInHandObjectAxis + 3);
  const torch::Tensor dist = (pos - goal_pos_).norm(2, -1);                               // [N, H]
  const torch::Tensor cos = (axis * goal_axis_).sum(-1) / axis.norm(2, -1).clamp_min(1e-6);  // scaled axes too
  const torch::Tensor dropped = (dist > cfg_.drop_distance_m).to(torch::kFloat32);
  const torch::Tensor step = cfg_.position_weight * dist - cfg_.orientation_weight * cos + cfg_.drop_weight * dropped;
  const torch::Tensor w = torch::pow(torch::full({h}, cfg_.gamma), torch::arange(h, torch::kFloat32));
  return (step * w).sum(1);
}

RotationCost::RotationCost(double goal_yaw, double start_u, double start_v, RotationCostConfig config)
    : cfg_(config) {
  cfg_.validate();
  if (!std::isfinite(goal_yaw) || !std::isfinite(start_u) || !std::isfinite(start_v)) {
    throw Error("rotation cost: the goal yaw or the start position is not finite");
  }
  goal_cs_ = torch::tensor({static_cast<float>(std::cos(goal_yaw)), static_cast<float>(std::sin(goal_yaw))});
  start_uv_ = torch::tensor({static_cast<float>(start_u), static_cast<float>(start_v)});
}

torch::Tensor RotationCost::evaluate(const torch::Tensor& traj, const torch::Tensor&) {
  const InHandLayout& l = inhandLayout("xhand");
  const int64_t h = traj.size(1);
  const torch::Tensor uv = traj.slice(2, l.position_begin, l.position_begin + l.position_dim);
  const torch::Tensor cs = traj.slice(2, l.orientation_begin, l.orientation_begin + l.orientation_dim);
  // the yaw error of the predicted (cos, sin), which a model does not keep on the circle:
  // 1 - cos normalises it, atan2 ignores its scale
  const torch::Tensor dot = (cs * goal_cs_).sum(-1);
  torch::Tensor orientation;
  if (cfg_.orientation_term == OrientationTerm::kAngle) {
    // |yaw - goal| = |atan2(goal x cs, goal . cs)|: the scale of a model's (cos, sin) cancels
    const torch::Tensor cross = cs.select(-1, 1) * goal_cs_[0] - cs.select(-1, 0) * goal_cs_[1];
    orientation = torch::atan2(cross, dot).abs();
  } else {
    orientation = 1 - dot / cs.norm(2, -1).clamp_min(1e-6);
  }
  const torch::Tensor dist = (uv - start_uv_).norm(2, -1);
  const torch::Tensor out = (dist > cfg_.drop_distance).to(torch::kFloat32);
  const torch::Tensor step =
      cfg_.orientation_weight * orientation + cfg_.position_weight * dist + cfg_.drop_weight * out;
  const torch::Tensor w = torch::pow(torch::full({h}, cfg_.gamma), torch::arange(h, torch::kFloat32));
  return (step * w).sum(1);
}

// ------------------------------------------------------------ smooth plans
namespace {
void checkMaxActionChange(double max_change) {
  if (!(max_change > 0 && max_change <= 2)) {
    throw Error("the largest action change a step must be in (0, 2] (actions are in [-1, 1]), got " +
                std::to_string(max_change));
  }
}
}  // namespace

RateLimitedActions::RateLimitedActions(std::unique_ptr<Dynamics> inner, double max_change)
    : inner_(std::move(inner)), max_change_(max_change) {
  if (!inner_) throw Error("rate-limited actions: no dynamics to plan through");
  checkMaxActionChange(max_change);
  setPrevious(Eigen::VectorXd::Zero(inner_->actionDim()));
}

void RateLimitedActions::setPrevious(const Eigen::VectorXd& action) {
  if (action.size() != actionDim() || !action.allFinite()) {
    throw Error("rate-limited actions: the previous action must be " + std::to_string(actionDim()) + " finite values");
  }
  const Eigen::VectorXf f = action.cwiseMax(-1.0).cwiseMin(1.0).cast<float>();
  previous_ = torch::from_blob(const_cast<float*>(f.data()), {f.size()}).clone();
}

torch::Tensor RateLimitedActions::actionsOf(const torch::Tensor& changes) const {
  const bool single = changes.dim() == 2;
  const torch::Tensor u = single ? changes.unsqueeze(0) : changes;
  torch::Tensor out = torch::empty_like(u);
  torch::Tensor a = previous_.expand({u.size(0), u.size(2)});
  for (int64_t t = 0; t < u.size(1); ++t) {
    a = (a + u.select(1, t) * max_change_).clamp(-1.0, 1.0);
    out.select(1, t).copy_(a);
  }
  return single ? out.squeeze(0) : out;
}

void RateLimitedActions::rollout(const torch::Tensor& start, const torch::Tensor& changes, torch::Tensor* trajectory) {
  inner_->rollout(start, actionsOf(changes), trajectory);
}

// ---------------------------------------------------------------- MPC
PlannerConfig inhandPlannerConfig() {
  PlannerConfig c;
  c.horizon = 7;
  c.iterations = 3;
  c.samples = 1000;
  c.elites = 20;
  c.beta = 0.2;
  c.epsilon = 0;  // the authors run all three iterations
  c.initial_variance = 1.0;
  c.warm_start = false;  // the authors: every step from mean 0, variance 1
  c.execute_mean = true;  // the authors execute the final mean's first action, never a lucky sample's
  return c;
}

InHandMpc::InHandMpc(std::shared_ptr<learn::LearnedInHandModel> model, PlannerConfig config,
                     InHandCostConfig cost, int threads)
    : cfg_(config), cost_cfg_(cost) {
  cfg_.validate(Method::kFmCem);
  auto learned = std::make_unique<InHandDynamics>(std::move(model), threads);
  learned_ = learned.get();
  dynamics_ = std::move(learned);
  cem_ = std::make_unique<CemOptimizer>(cfg_);
}

InHandMpc::InHandMpc(std::unique_ptr<Dynamics> dynamics, PlannerConfig config, InHandCostConfig cost)
    : cfg_(config), cost_cfg_(cost), dynamics_(std::move(dynamics)) {
  if (!dynamics_ || (dynamics_->stateDim() != kInHandStateDim && dynamics_->stateDim() != kRotationStateDim)) {
    throw Error("in-hand planner: the dynamics must be in-hand dynamics (21-d MyoHand or 16-d XHAND states)");
  }
  cfg_.validate(Method::kFmCem);
  cem_ = std::make_unique<CemOptimizer>(cfg_);
}

InHandDynamics& InHandMpc::dynamics() {
  if (!learned_) throw Error("in-hand planner: this planner plans through the simulator, not a learned model");
  return *learned_;
}

// ------------------------------------------------------------------------- SIM+CEM
InHandSimDynamics::InHandSimDynamics(const InHandEnv* env, int threads) : env_(env) {
  if (!env_) throw Error("in-hand SIM+CEM needs the episode's environment");
  if (env_->options().hand_only) throw Error("in-hand SIM+CEM: a hand-only environment has no object to plan for");
  workers_.assign(std::max(1, threads), nullptr);
}

InHandSimDynamics::~InHandSimDynamics() {
  for (mjData* d : workers_)
    if (d) mj_deleteData(d);
}

void InHandSimDynamics::rollout(const torch::Tensor&, const torch::Tensor& actions, torch::Tensor* traj) {
  const mjModel* m = env_->mjmodel();
  if (m != bound_) {  // a reset drew another variant: new data for its model
    for (mjData*& d : workers_) {
      if (d) mj_deleteData(d);
      d = mj_makeData(m);
      if (!d) throw Error("MuJoCo: cannot allocate mjData for in-hand SIM+CEM");
    }
    bound_ = m;
  }
  const int64_t n = actions.size(0), h = actions.size(1), a = actions.size(2);
  if (a != actionDim()) throw Error("in-hand SIM+CEM: actions have " + std::to_string(a) + " values, expected 39");
  if (!traj->defined() || traj->size(0) != n || traj->size(1) != h) *traj = torch::empty({n, h, kInHandStateDim});
  const torch::Tensor acts = actions.contiguous();
  const float* in = acts.data_ptr<float>();
  float* out = traj->data_ptr<float>();
  const mjData* start = env_->mjdata();
  const int frames = env_->options().frames_per_step;
  auto work = [&](size_t w) {
    mjData* d = workers_[w];
    std::vector<double> action(a);
    for (int64_t i = static_cast<int64_t>(w); i < n; i += static_cast<int64_t>(workers_.size())) {
      d->time = start->time;
      std::copy(start->qpos, start->qpos + m->nq, d->qpos);
      std::copy(start->qvel, start->qvel + m->nv, d->qvel);
      std::copy(start->act, start->act + m->na, d->act);
      std::copy(start->qacc_warmstart, start->qacc_warmstart + m->nv, d->qacc_warmstart);
      std::copy(start->mocap_pos, start->mocap_pos + 3 * m->nmocap, d->mocap_pos);
      std::copy(start->mocap_quat, start->mocap_quat + 4 * m->nmocap, d->mocap_quat);
      for (int64_t t = 0; t < h; ++t) {
        const float* at = in + (i * h + t) * a;
        for (int64_t k = 0; k < a; ++k) action[k] = std::isfinite(at[k]) ? at[k] : 0.0;
        env_->writeControls(action.data(), d);
        for (int f = 0; f < frames; ++f) mj_step(m, d);
        const Eigen::VectorXd s = env_->stateOf(d);
        for (int k = 0; k < kInHandStateDim; ++k) out[(i * h + t) * kInHandStateDim + k] = static_cast<float>(s[k]);
      }
    }
  };
  std::vector<std::thread> pool;
  for (size_t w = 1; w < workers_.size() && static_cast<int64_t>(w) < n; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& t : pool) t.join();
}

// ------------------------------------------------------------------------- XHAND SIM+CEM
RotationSimDynamics::RotationSimDynamics(const ObjectScene* scene, int frames_per_step, int threads)
    : scene_(scene), frames_(frames_per_step) {
  if (!scene_) throw Error("rotation SIM+CEM needs the scene");
  if (frames_ < 1) throw Error("rotation SIM+CEM: frames_per_step must be >= 1");
  for (int t = 0; t < std::max(1, threads); ++t) {
    mjData* d = mj_makeData(scene_->mj());
    if (!d) throw Error("MuJoCo: cannot allocate mjData for rotation SIM+CEM");
    workers_.push_back(d);
  }
}

RotationSimDynamics::~RotationSimDynamics() {
  for (mjData* d : workers_) mj_deleteData(d);
}

Eigen::VectorXd RotationSimDynamics::stateOf(const mjData* d) const {
  return rotationStateOfPose(scene_->jointPositionsOf(d), start_, scene_->objectPoseOf(d), start_yaw_);
}

void RotationSimDynamics::rollout(const torch::Tensor&, const torch::Tensor& actions, torch::Tensor* traj) {
  const mjModel* m = scene_->mj();
  const int64_t n = actions.size(0), h = actions.size(1), a = actions.size(2);
  if (a != actionDim()) throw Error("rotation SIM+CEM: actions have " + std::to_string(a) + " values, expected 12");
  if (!traj->defined() || traj->size(0) != n || traj->size(1) != h) *traj = torch::empty({n, h, kRotationStateDim});
  const torch::Tensor acts = actions.contiguous();
  const float* in = acts.data_ptr<float>();
  float* out = traj->data_ptr<float>();
  const mjData* live = scene_->mjdata();
  auto work = [&](size_t w) {
    mjData* d = workers_[w];
    Eigen::VectorXd action(a);
    for (int64_t i = static_cast<int64_t>(w); i < n; i += static_cast<int64_t>(workers_.size())) {
      mj_copyData(d, m, live);
      for (int64_t t = 0; t < h; ++t) {
        for (int64_t k = 0; k < a; ++k) action[k] = in[(i * h + t) * a + k];
        scene_->writeControls(action, d);
        for (int f = 0; f < frames_; ++f) mj_step(m, d);
        Eigen::VectorXd s = stateOf(d);
        if (keep_tag_ && !scene_->tagInSight(d, tag_eye_)) s[12] = s[13] = 10;  // out of the image: lost
        for (int k = 0; k < kRotationStateDim; ++k) out[(i * h + t) * kRotationStateDim + k] = static_cast<float>(s[k]);
      }
    }
  };
  std::vector<std::thread> pool;
  for (size_t w = 1; w < workers_.size() && static_cast<int64_t>(w) < n; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& t : pool) t.join();
}

void InHandMpc::reseed(std::uint64_t seed) {
  cfg_.seed = seed;
  cem_ = std::make_unique<CemOptimizer>(cfg_);
  resetEpisode();
}

void InHandMpc::resetEpisode() {
  cem_->resetMemory();
  previous_state_.resize(0);
  if (limiter_) limiter_->setPrevious(Eigen::VectorXd::Zero(limiter_->actionDim()));
}

void InHandMpc::limitActionChange(double max_change) {
  checkMaxActionChange(max_change);  // before the dynamics move: a refused limit leaves the planner as it was
  if (limiter_) {
    dynamics_ = limiter_->release();
    limiter_ = nullptr;
  }
  auto limited = std::make_unique<RateLimitedActions>(std::move(dynamics_), max_change);
  limiter_ = limited.get();
  dynamics_ = std::move(limited);
  cem_->resetMemory();  // a plan of actions is not a plan of changes
}

Eigen::VectorXd InHandMpc::act(const Eigen::VectorXd& state, const Eigen::Vector3d& goal_position,
                               const Eigen::Vector3d& goal_axis, PlanResult* result) {
  if (state.size() != kInHandStateDim) {
    throw Error("in-hand state has " + std::to_string(state.size()) + " values, expected 21");
  }
  if (!goal_position.allFinite() || !goal_axis.allFinite() || goal_axis.norm() < 1e-9) {
    throw Error("in-hand planner: the goal is not finite (or the goal axis is zero)");
  }
  InHandCost cost(goal_position, goal_axis, cost_cfg_);
  return act(state, cost, result);
}

Eigen::VectorXd InHandMpc::act(const Eigen::VectorXd& state, Cost& cost, PlanResult* result) {
  const int dim = dynamics_->stateDim();
  if (state.size() != dim) {
    throw Error("in-hand state has " + std::to_string(state.size()) + " values, expected " + std::to_string(dim));
  }
  if (!state.allFinite()) throw Error("in-hand planner: the state is not finite");
  if (learned_ && learned_->velocityInput()) {
    learned_->setStartVelocity(previous_state_.size() == dim ? Eigen::VectorXd(state - previous_state_)
                                                             : Eigen::VectorXd::Zero(dim));
  }
  previous_state_ = state;
  const Eigen::VectorXf s = state.cast<float>();
  const torch::Tensor start = torch::from_blob(const_cast<float*>(s.data()), {dim}).clone();
  PlanResult r = cem_->plan(start, *dynamics_, cost, nullptr);
  cem_->shift();
  if (limiter_) r.actions = limiter_->actionsOf(r.actions);  // the plan's changes -> its actions
  const torch::Tensor first = r.actions[0].to(torch::kFloat64).contiguous().clamp(-1.0, 1.0);
  Eigen::VectorXd a = Eigen::Map<const Eigen::VectorXd>(first.data_ptr<double>(), first.numel());
  if (!a.allFinite()) throw Error("in-hand planner produced a non-finite action");
  if (limiter_) limiter_->setPrevious(a);
  if (result) *result = std::move(r);
  return a;
}

}  // namespace modex::plan

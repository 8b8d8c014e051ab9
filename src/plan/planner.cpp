#include "modex/plan/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "modex/core/error.h"

namespace modex::plan {

// ---------------------------------------------------------------- names
const std::vector<std::string>& methodNames() {
  static const std::vector<std::string> names = {"modex", "fm_cem", "fm_rs", "fm_bgd", "sim_cem"};
  return names;
}

Method parseMethod(const std::string& name) {
  const auto& n = methodNames();
  for (size_t i = 0; i < n.size(); ++i) {
    if (n[i] == name) return static_cast<Method>(i);
  }
  throw Error("unknown method '" + name + "' (expected modex, fm_cem, fm_rs, fm_bgd or sim_cem)");
}

std::string methodName(Method m) { return methodNames()[static_cast<size_t>(m)]; }

// ---------------------------------------------------------------- config
PlannerConfig PlannerConfig::defaults(Setting setting, const std::string& hand) {
  PlannerConfig c;
  if (setting == Setting::kQuasiStatic) {  // the paper's Table 2
    c.horizon = 1;
    c.iterations = 5;
    c.samples = 400;
    c.elites = 20;
    c.beta = 0.1;
    c.epsilon = 1e-3;
    c.rs_samples = 10000;
  } else {
    c.horizon = 3;
    c.iterations = 3;
    c.samples = 600;
    c.elites = 20;
    c.beta = 0.2;
    c.epsilon = 1e-2;
    c.rs_samples = 50000;
  }
  // the authors' constant initial variances, used when a model has no sigma
  if (hand == "myohand") c.prior_variance_fallback = 0.45;
  if (hand == "shadow") c.prior_variance_fallback = 0.5;
  if (hand == "allegro") c.prior_variance_fallback = 0.25;
  if (hand == "robotiq") c.prior_variance_fallback = 0.4;
  return c;
}

void PlannerConfig::validate(Method method) const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("planner configuration: " + what);
  };
  require(horizon >= 1 && horizon <= 1000, "horizon must be in [1, 1000]");
  require(threads >= 1 && threads <= maxPlannerThreads(),
          "threads must be in [1, " + std::to_string(maxPlannerThreads()) + "] (4 x this machine's " +
              std::to_string(hardwareThreads()) + " cores), got " + std::to_string(threads));
  if (method == Method::kModex || method == Method::kFmCem || method == Method::kSimCem) {
    require(samples >= 1, "samples must be >= 1");
    require(elites >= 1 && elites <= samples, "elites must be in [1, samples]");
    require(iterations >= 1, "iterations must be >= 1");
    require(beta >= 0 && beta < 1, "beta must be in [0, 1)");
    require(epsilon >= 0, "epsilon must be >= 0");
    require(initial_variance > 0 && prior_variance_fallback > 0, "variances must be > 0");
  }
  if (method == Method::kFmRs) require(rs_samples >= 1, "rs_samples must be >= 1");
  if (method == Method::kFmBgd) {
    require(bgd_batch >= 1 && bgd_steps >= 1, "bgd_batch and bgd_steps must be >= 1");
    require(bgd_learning_rate > 0, "bgd_learning_rate must be > 0");
  }
}

// ---------------------------------------------------------------- dynamics
torch::Tensor Dynamics::rolloutDifferentiable(const torch::Tensor&, const torch::Tensor&) {
  throw Error("these dynamics are not differentiable (fm_bgd needs the learned forward model)");
}

LearnedDynamics::LearnedDynamics(std::shared_ptr<learn::InternalModel> model, int threads)
    : model_(std::move(model)) {
  if (model_->info().kind != learn::ModelKind::kForward) throw Error("LearnedDynamics needs a forward model");
  if (threads < 1) throw Error("learned dynamics: threads must be >= 1");
  torch::NoGradGuard no_grad;
  auto& layers = model_->net()->layers;
  for (size_t i = 0; i < layers->size(); ++i) {  // no weight gradients in fm_bgd's differentiable rollout
    auto lin = layers[i]->as<torch::nn::Linear>();
    lin->weight.set_requires_grad(false);
    lin->bias.set_requires_grad(false);
  }
  // the first layer split into its state and action parts: no concatenation per step
  const DenseStack net(model_->net(), {stateDim(), actionDim()});
  for (int t = 0; t < threads; ++t) workspaces_.push_back({net.workspace(), torch::Tensor()});
  pool_ = std::make_unique<PartPool>(threads);
  mean_ = torch::tensor(model_->info().state_mean);
  std_ = torch::tensor(model_->info().state_std);
}

double LearnedDynamics::flopsPerStep() const { return workspaces_.front().net.flopsPerRow(); }

void LearnedDynamics::rolloutPart(Workspace& w, const torch::Tensor& start_n, const torch::Tensor& actions,
                                  torch::Tensor traj) {
  const int64_t n = actions.size(0), h = actions.size(1), s = stateDim();
  if (!w.state_n.defined() || w.state_n.size(0) < n) w.state_n = torch::empty({n, s});
  torch::Tensor state = w.state_n.narrow(0, 0, n);
  state.copy_(start_n.expand({n, s}));
  for (int64_t t = 0; t < h; ++t) {
    const torch::Tensor& out = w.net.run({state, actions.select(1, t)});
    torch::Tensor step = traj.select(1, t);
    torch::addcmul_out(step, mean_, out, std_);  // denormalised: out * std + mean
    state.copy_(out);
  }
}

void LearnedDynamics::rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* traj) {
  torch::NoGradGuard no_grad;
  if (actions.dim() != 3 || actions.size(2) != actionDim()) {
    throw Error("learned dynamics: actions must be [N, H, " + std::to_string(actionDim()) + "]");
  }
  const int64_t n = actions.size(0), h = actions.size(1);
  if (!traj->defined() || traj->size(0) != n || traj->size(1) != h) *traj = torch::empty({n, h, stateDim()});
  const torch::Tensor start_n = model_->normalise(start.reshape({1, -1}));
  torch::Tensor& out = *traj;
  pool_->run(n, [&](int part, int64_t lo, int64_t hi) {
    torch::NoGradGuard guard;  // grad mode is per thread
    rolloutPart(workspaces_[part], start_n, actions.slice(0, lo, hi), out.slice(0, lo, hi));
  });
}

torch::Tensor LearnedDynamics::rolloutDifferentiable(const torch::Tensor& start, const torch::Tensor& actions) {
  const int64_t n = actions.size(0), h = actions.size(1);
  torch::Tensor s = model_->normalise(start.reshape({1, -1})).expand({n, stateDim()});
  std::vector<torch::Tensor> out;
  for (int64_t t = 0; t < h; ++t) {
    s = model_->predictNextNormalised(s, actions.select(1, t));
    out.push_back(model_->denormalise(s));
  }
  return torch::stack(out, 1);
}

// A sample whose predicted cost is NaN or inf (a model or cost function that diverges
// there) must never be chosen: it ranks last. When every sample does, the plan fails
// with that reason instead of an internal error.
namespace {
torch::Tensor finiteOrWorst(const torch::Tensor& costs) {
  return torch::nan_to_num(costs, INFINITY, INFINITY, INFINITY);  // NaN, +inf and -inf all rank last
}
void requireSomeFiniteCost(double best, const char* optimiser) {
  if (!std::isfinite(best)) {
    throw Error(std::string(optimiser) +
                ": every sampled plan has a non-finite predicted cost (the model or the cost function "
                "diverges from this state)");
  }
}
}  // namespace

// ---------------------------------------------------------------- costs
ReachCost::ReachCost(torch::Tensor target, double gamma) : target_(std::move(target)), gamma_(gamma) {}

torch::Tensor ReachCost::evaluate(const torch::Tensor& traj, const torch::Tensor&) {
  const int64_t n = traj.size(0), h = traj.size(1);
  if (!weights_.defined() || weights_.size(0) != h) {
    weights_ = torch::pow(torch::full({h}, gamma_), torch::arange(h, torch::kFloat32));
  }
  if (traj.requires_grad() && torch::GradMode::is_enabled()) {  // fm_bgd differentiates through it
    return ((traj - target_.reshape({1, 1, -1})).norm(2, -1) * weights_).sum(1);
  }
  if (!diff_.defined() || !diff_.sizes().equals(traj.sizes())) {  // CEM's iterations reuse these
    diff_ = torch::empty(traj.sizes());
    dist_ = torch::empty({n, h});
  }
  torch::sub_out(diff_, traj, target_.reshape({1, 1, -1}));
  torch::norm_out(dist_, diff_, 2, std::vector<int64_t>{-1});
  return dist_.mul_(weights_).sum(1);
}

double meanFingertipDistance(const torch::Tensor& state, const torch::Tensor& target) {
  return (state.reshape({-1, 3}) - target.reshape({-1, 3})).norm(2, -1).mean().item<double>();
}

double authorsReachError(const torch::Tensor& state, const torch::Tensor& target) {
  return (state.reshape({-1}) - target.reshape({-1})).norm().item<double>() / 5.0;
}

// ---------------------------------------------------------------- CEM
namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

namespace {
const std::vector<int64_t> kSampleDim{0};
// Every optimiser's random stream: seeded at construction, and again per episode (reseed).
torch::Generator cpuGenerator(std::uint64_t seed) { return at::make_generator<at::CPUGeneratorImpl>(seed); }
}  // namespace

void CemOptimizer::reseed(std::uint64_t seed) { gen_ = cpuGenerator(seed); }

CemOptimizer::CemOptimizer(PlannerConfig config)
    : cfg_(config), gen_(cpuGenerator(config.seed)) {}

PlanResult CemOptimizer::plan(const torch::Tensor& start, Dynamics& dyn, Cost& cost, const Prior* prior) {
  torch::NoGradGuard no_grad;
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t h = cfg_.horizon, a = dyn.actionDim(), n = cfg_.samples;
  torch::Tensor mean, var;
  if (prior) {
    mean = prior->mean.clone();
    var = prior->variance.clone();
  } else if (cfg_.warm_start && mean_.defined() && mean_.size(0) == h && mean_.size(1) == a) {
    mean = mean_.clone();  // updated in place below; the memory changes only when a plan is made
    var = var_.clone();
  } else {
    mean = torch::zeros({h, a});
    var = torch::full({h, a}, cfg_.initial_variance);
  }
  const int64_t k = cfg_.elites;
  if (!noise_.defined() || noise_.size(0) != n || noise_.size(1) != h || noise_.size(2) != a) {
    noise_ = torch::empty({n, h, a});
    samples_ = torch::empty({n, h, a});
    bound_ = torch::empty({h, a});
    elites_ = torch::empty({k, h, a});
    elite_mean_ = torch::empty({h, a});
    elite_var_ = torch::empty({h, a});
    top_costs_ = torch::empty({k});
    top_index_ = torch::empty({k}, torch::kLong);
  }
  mean = mean.contiguous();
  var = var.contiguous();
  PlanResult r;
  torch::Tensor best_actions;
  double best_cost = INFINITY;
  for (int it = 0; it < cfg_.iterations; ++it) {
    // keep the samples' spread inside the action bounds: std = sqrt(min((1 - |mean|)^2, var))
    torch::abs_out(bound_, mean);
    bound_.neg_().add_(1).pow_(2);
    torch::minimum_out(bound_, bound_, var);
    bound_.sqrt_();
    noise_.normal_(0.0, 1.0, gen_);
    torch::addcmul_out(samples_, mean, noise_, bound_);
    samples_.clamp_(-1.0, 1.0);
    dyn.rollout(start, samples_, &trajectory_);
    const torch::Tensor costs = finiteOrWorst(cost.evaluate(trajectory_, samples_)).to(torch::kFloat32);
    torch::topk_out(top_costs_, top_index_, costs, k, 0, /*largest=*/false, /*sorted=*/true);
    torch::index_select_out(elites_, samples_, 0, top_index_);
    const double c0 = top_costs_.data_ptr<float>()[0];
    if (c0 < best_cost) {
      best_cost = c0;
      best_actions = elites_[0].clone();
    }
    // new = beta * old + (1 - beta) * elites, in place
    torch::mean_out(elite_mean_, elites_, kSampleDim);
    torch::var_out(elite_var_, elites_, kSampleDim, /*unbiased=*/false);
    mean.mul_(cfg_.beta).add_(elite_mean_.mul_(1 - cfg_.beta));
    var.mul_(cfg_.beta).add_(elite_var_.mul_(1 - cfg_.beta));
    r.samples_used += n;
    r.iterations = it + 1;
    const float* v = var.data_ptr<float>();
    if (*std::max_element(v, v + var.numel()) < cfg_.epsilon) break;
  }
  requireSomeFiniteCost(best_cost, "CEM");
  // the final mean, unless a sample was predicted to do better
  torch::Tensor mean_traj;
  dyn.rollout(start, mean.unsqueeze(0), &mean_traj);
  const double mean_cost = cost.evaluate(mean_traj, mean.unsqueeze(0)).item<double>();
  if (mean_cost <= best_cost || cfg_.execute_mean) {
    r.actions = mean.clone();
    r.predicted = mean_traj[0].clone();
    r.cost = mean_cost;
  } else {
    r.actions = best_actions;
    torch::Tensor tr;
    dyn.rollout(start, best_actions.unsqueeze(0), &tr);
    r.predicted = tr[0].clone();
    r.cost = best_cost;
  }
  mean_ = mean;
  var_ = var;
  r.compute_ms = msSince(t0);
  return r;
}

void CemOptimizer::shift() {
  if (!mean_.defined()) return;
  const int64_t a = mean_.size(1);
  mean_ = torch::cat({mean_.slice(0, 1), torch::zeros({1, a})}, 0);
  var_ = torch::cat({var_.slice(0, 1) + 0.1, torch::ones({1, a})}, 0);
}

// ---------------------------------------------------------------- random shooting
void RandomShooting::reseed(std::uint64_t seed) { gen_ = cpuGenerator(seed); }

RandomShooting::RandomShooting(PlannerConfig config)
    : cfg_(config), gen_(cpuGenerator(config.seed)) {}

PlanResult RandomShooting::plan(const torch::Tensor& start, Dynamics& dyn, Cost& cost, const Prior*) {
  torch::NoGradGuard no_grad;
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t h = cfg_.horizon, a = dyn.actionDim(), chunk = std::min<int64_t>(cfg_.rs_samples, 10000);
  if (!samples_.defined() || samples_.size(0) != chunk || samples_.size(1) != h) samples_ = torch::empty({chunk, h, a});
  PlanResult r;
  double best = INFINITY;
  for (int64_t done = 0; done < cfg_.rs_samples; done += chunk) {
    const int64_t n = std::min(chunk, cfg_.rs_samples - done);
    torch::Tensor s = samples_.slice(0, 0, n);
    s.uniform_(-1.0, 1.0, gen_);
    dyn.rollout(start, s, &trajectory_);
    const torch::Tensor costs = finiteOrWorst(cost.evaluate(trajectory_, s));
    const auto m = costs.min(0);
    const double c = std::get<0>(m).item<double>();
    if (c < best) {
      best = c;
      const int64_t i = std::get<1>(m).item<int64_t>();
      r.actions = s[i].clone();
      r.predicted = trajectory_[i].clone();
    }
    r.samples_used += n;
  }
  requireSomeFiniteCost(best, "random shooting");
  r.cost = best;
  r.iterations = 1;
  r.compute_ms = msSince(t0);
  return r;
}

// ---------------------------------------------------------------- batch gradient descent
void BatchGradientDescent::reseed(std::uint64_t seed) { gen_ = cpuGenerator(seed); }

BatchGradientDescent::BatchGradientDescent(PlannerConfig config)
    : cfg_(config), gen_(cpuGenerator(config.seed)) {}

PlanResult BatchGradientDescent::plan(const torch::Tensor& start, Dynamics& dyn, Cost& cost, const Prior*) {
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t b = cfg_.bgd_batch, h = cfg_.horizon, a = dyn.actionDim();
  torch::Tensor x = torch::randn({b, h, a}, gen_).mul_(0.5).requires_grad_(true);
  torch::optim::Adam opt({x}, torch::optim::AdamOptions(cfg_.bgd_learning_rate));
  for (int step = 0; step < cfg_.bgd_steps; ++step) {
    opt.zero_grad();
    const torch::Tensor actions = 2 * torch::sigmoid(x) - 1;  // squashed into the bounds
    const torch::Tensor loss = cost.evaluate(dyn.rolloutDifferentiable(start, actions), actions).sum();
    loss.backward();
    opt.step();
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor actions = 2 * torch::sigmoid(x) - 1;
  torch::Tensor traj;
  dyn.rollout(start, actions, &traj);
  const auto m = finiteOrWorst(cost.evaluate(traj, actions)).min(0);
  requireSomeFiniteCost(std::get<0>(m).item<double>(), "batch gradient descent");
  const int64_t i = std::get<1>(m).item<int64_t>();
  PlanResult r;
  r.actions = actions[i].clone();
  r.predicted = traj[i].clone();
  r.cost = std::get<0>(m).item<double>();
  r.samples_used = b * cfg_.bgd_steps;
  r.iterations = cfg_.bgd_steps;
  r.compute_ms = msSince(t0);
  return r;
}

std::unique_ptr<Optimizer> makeOptimizer(Method method, const PlannerConfig& config) {
  config.validate(method);
  switch (method) {
    case Method::kFmRs:
      return std::make_unique<RandomShooting>(config);
    case Method::kFmBgd:
      return std::make_unique<BatchGradientDescent>(config);
    default:
      return std::make_unique<CemOptimizer>(config);
  }
}

Prior inversePrior(learn::InternalModel& inverse, const torch::Tensor& state, const torch::Tensor& target,
                   int horizon, double fallback_variance) {
  torch::NoGradGuard no_grad;
  const torch::Tensor a = inverse.predictAction(state.reshape({1, -1}), target.reshape({1, -1}));
  Prior p;
  p.mean = a.expand({horizon, a.size(1)}).clone();
  const auto& sigma = inverse.info().sigma;
  if (sigma.empty()) {
    p.variance = torch::full({horizon, a.size(1)}, fallback_variance);
  } else {
    const torch::Tensor std_ = torch::tensor(sigma) * std::sqrt(M_PI / 2.0);
    p.variance = std_.pow(2).clamp_min(1e-4).expand({horizon, a.size(1)}).clone();
  }
  return p;
}

}  // namespace modex::plan

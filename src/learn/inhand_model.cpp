#include "modex/learn/inhand_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <random>
#include <sstream>

#include "adam_io.h"
#include "modex/core/error.h"
#include "modex/core/threads.h"

namespace fs = std::filesystem;

namespace modex::learn {

// ------------------------------------------------------------------ names
const std::vector<std::string>& inhandMethodNames() {
  static const std::vector<std::string> names = {"ours", "ours_end2end", "pddm", "pddm_msl"};
  return names;
}

InHandMethod parseInHandMethod(const std::string& name) {
  const auto& n = inhandMethodNames();
  for (size_t i = 0; i < n.size(); ++i) {
    if (n[i] == name) return static_cast<InHandMethod>(i);
  }
  throw Error("unknown in-hand method '" + name + "' (known: ours, ours_end2end, pddm, pddm_msl)");
}

std::string inhandMethodName(InHandMethod m) { return inhandMethodNames()[static_cast<size_t>(m)]; }

// ------------------------------------------------------------------ info
nlohmann::json InHandModelInfo::toJson() const {
  return {{"type", "inhand_model"},
          {"format_version", kInHandModelFormatVersion},
          {"method", inhandMethodName(method)},
          {"task", task},
          {"hand", hand},
          {"state_dim", state_dim},
          {"action_dim", action_dim},
          {"frames_per_step", frames_per_step},
          {"hidden", hidden},
          {"residual", residual},
          {"velocity_input", velocity_input},
          {"velocity_std", velocity_std},
          {"state_mean", state_mean},
          {"state_std", state_std},
          {"hand_model", hand_model},
          {"training", training},
          {"provenance", provenance}};
}

InHandModelInfo InHandModelInfo::fromJson(const nlohmann::json& j, const std::string& where) {
  try {
    if (j.value("type", "") != "inhand_model") {
      throw Error(where + " is not an in-hand model (type '" + j.value("type", "") + "')");
    }
    if (j.value("format_version", 0) != kInHandModelFormatVersion) {
      throw Error(where + " has in-hand model format " + std::to_string(j.value("format_version", 0)) +
                  ", this build reads " + std::to_string(kInHandModelFormatVersion));
    }
    InHandModelInfo i;
    i.method = parseInHandMethod(j.at("method").get<std::string>());
    i.task = j.at("task").get<std::string>();
    i.hand = j.at("hand").get<std::string>();
    i.state_dim = j.at("state_dim");
    i.action_dim = j.at("action_dim");
    i.frames_per_step = j.at("frames_per_step");
    i.hidden = j.at("hidden").get<std::vector<int>>();
    i.residual = j.value("residual", false);
    i.velocity_input = j.value("velocity_input", false);
    i.velocity_std = j.value("velocity_std", std::vector<float>());
    i.state_mean = j.at("state_mean").get<std::vector<float>>();
    i.state_std = j.at("state_std").get<std::vector<float>>();
    i.hand_model = j.value("hand_model", nlohmann::json());
    i.training = j.value("training", nlohmann::json());
    i.provenance = j.value("provenance", nlohmann::json());
    const InHandLayout& layout = inhandLayout(i.hand);
    if (i.state_dim != layout.stateDim() || i.action_dim != layout.action_dim || i.hidden.empty() ||
        i.state_mean.size() != static_cast<size_t>(i.state_dim) || i.state_std.size() != i.state_mean.size() ||
        (i.velocity_input && i.velocity_std.size() != i.state_mean.size())) {
      throw Error(where + ": inconsistent dimensions (state " + std::to_string(i.state_dim) + ", action " +
                  std::to_string(i.action_dim) + ", normaliser " + std::to_string(i.state_mean.size()) + ")");
    }
    return i;
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": malformed in-hand model header (" + e.what() + ")");
  }
}

// ------------------------------------------------------------------ network
InHandNetImpl::InHandNetImpl(const InHandModelInfo& info, const ModelInfo* hand_architecture)
    : factorized(isFactorized(info.method)),
      residual(info.residual),
      velocity_input(info.velocity_input),
      hand_dim(info.layout().hand_dim),
      state_dim(info.state_dim) {
  const int velocity_width = velocity_input ? info.state_dim : 0;
  if (velocity_input) velocity_scale = register_buffer("velocity_scale", torch::zeros({info.state_dim}));
  if (factorized) {
    if (!hand_architecture) {
      throw Error("method '" + inhandMethodName(info.method) + "' needs the pretrained hand model");
    }
    const ModelInfo& h = *hand_architecture;
    hand = register_module("hand", Mlp(h.inputs(), h.hidden, h.outputs()));
    external = register_module("external", Mlp(info.state_dim + velocity_width, info.hidden, info.state_dim));
    // the affine maps between this model's normalisation and the hand model's;
    // buffers, so they travel with the module (zero until the normaliser is set)
    to_hand_scale = register_buffer("to_hand_scale", torch::zeros({hand_dim}));
    to_hand_shift = register_buffer("to_hand_shift", torch::zeros({hand_dim}));
    from_hand_scale = register_buffer("from_hand_scale", torch::zeros({hand_dim}));
    from_hand_shift = register_buffer("from_hand_shift", torch::zeros({hand_dim}));
  } else {
    external = register_module("external",
                               Mlp(info.state_dim + info.action_dim + velocity_width, info.hidden, info.state_dim));
  }
}

torch::Tensor InHandNetImpl::handInput(const torch::Tensor& state_n) const {
  return state_n.slice(1, 0, hand_dim) * to_hand_scale + to_hand_shift;
}

torch::Tensor InHandNetImpl::handOutputToState(const torch::Tensor& hand_next_n) const {
  return hand_next_n * from_hand_scale + from_hand_shift;
}

torch::Tensor InHandNetImpl::forward(const torch::Tensor& state_n, const torch::Tensor& action,
                                     const torch::Tensor& velocity_n) {
  std::vector<torch::Tensor> extra;
  if (velocity_input) extra.push_back((velocity_n.defined() ? velocity_n : torch::zeros_like(state_n)) * velocity_scale);
  if (!factorized) {
    std::vector<torch::Tensor> in = {state_n, action};
    in.insert(in.end(), extra.begin(), extra.end());
    const torch::Tensor out = external->forward(torch::cat(in, 1));
    return residual ? state_n + out : out;
  }
  const torch::Tensor hand_next = handOutputToState(hand->forward(torch::cat({handInput(state_n), action}, 1)));
  const torch::Tensor base = torch::cat({hand_next, state_n.slice(1, hand_dim)}, 1);
  std::vector<torch::Tensor> in = {base};
  in.insert(in.end(), extra.begin(), extra.end());
  const torch::Tensor out = external->forward(extra.empty() ? base : torch::cat(in, 1));
  return residual ? base + out : out;
}

namespace {
// hand_n = (s - hm) / hs with s = s_n * sd + m  =>  hand_n = s_n * (sd / hs) + (m - hm) / hs
void setHandMaps(InHandNetImpl& net, const InHandModelInfo& info, const nlohmann::json& hand_info) {
  if (net.velocity_input) {
    torch::NoGradGuard no_grad;
    for (int k = 0; k < net.state_dim; ++k) net.velocity_scale[k] = info.state_std[k] / info.velocity_std[k];
  }
  if (!net.factorized) return;
  const auto hm = hand_info.at("state_mean").get<std::vector<float>>();
  const auto hs = hand_info.at("state_std").get<std::vector<float>>();
  torch::NoGradGuard no_grad;
  for (int k = 0; k < net.hand_dim; ++k) {
    const float m = info.state_mean[k], sd = info.state_std[k];
    net.to_hand_scale[k] = sd / hs[k];
    net.to_hand_shift[k] = (m - hm[k]) / hs[k];
    net.from_hand_scale[k] = hs[k] / sd;
    net.from_hand_shift[k] = (hm[k] - m) / sd;
  }
}
}  // namespace

void checkInHandHandModel(const InternalModel& hand_model, int frames_per_step, const std::string& where,
                          const std::string& hand) {
  const ModelInfo& h = hand_model.info();
  const InHandLayout& layout = inhandLayout(hand);
  auto refuse = [&](const std::string& why) {
    throw Error(where + " cannot be the in-hand hand model: " + why);
  };
  if (h.kind != ModelKind::kForward) refuse("it is an inverse model, a forward model is needed");
  if (h.hand != hand) refuse("it models the hand '" + h.hand + "', this in-hand model is for '" + hand + "'");
  if (h.state_dim != layout.hand_dim || h.action_dim != layout.action_dim) {
    refuse("its dims are state " + std::to_string(h.state_dim) + " / action " + std::to_string(h.action_dim) +
           ", expected " + std::to_string(layout.hand_dim) + " " +
           (layout.hand_state == "joints" ? "joint positions (a model over fingertips has 15)" : "fingertip coordinates") +
           " / " + std::to_string(layout.action_dim) + " actions");
  }
  if (hand == "xhand") {
    // the real-world rotation runs at the XHAND's 10 Hz: the sequential step
    if (h.setting != Setting::kSequential) {
      refuse("it was trained in the quasi-static setting; the rotation runs in the sequential one (10 Hz, 50 frames)");
    }
    return;
  }
  const nlohmann::json& p = h.provenance;
  if (p.value("scene", "") != "inhand") {
    refuse("it was not trained in the in-hand scene's palm-up pose (provenance scene '" + p.value("scene", "") +
           "'; a reach model sees the hand in another pose and frame): pretrain one with `modex eval inhand`");
  }
  if (p.value("frames_per_step", 0) != frames_per_step) {
    refuse("its step is " + std::to_string(p.value("frames_per_step", 0)) + " frames, the task's is " +
           std::to_string(frames_per_step));
  }
}

// ------------------------------------------------------------------ training config
void InHandTrainConfig::validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("in-hand training configuration: " + what);
  };
  require(epochs >= 0, "epochs must be >= 0");
  require(batch_size >= 1, "batch_size must be >= 1");
  require(learning_rate > 0 && std::isfinite(learning_rate), "learning_rate must be > 0");
  require(horizon >= 1 && horizon <= 50, "horizon must be in [1, 50]");
  require(discount > 0 && discount <= 1, "discount must be in (0, 1]");
  require(weight_decay >= 0, "weight_decay must be >= 0");
  require(validation_fraction > 0 && validation_fraction < 1, "validation_fraction must be in (0, 1)");
  checkedThreadCount(threads, "in-hand training configuration: threads");
  require(object_weight > 0 && std::isfinite(object_weight), "object_weight must be > 0");
}

InHandTrainConfig defaultInHandTrainConfig(InHandMethod method) {
  InHandTrainConfig c;
  c.horizon = method == InHandMethod::kPddm ? 1 : 10;
  if (!isFactorized(method)) c.weight_decay = 1e-6;
  return c;
}

std::vector<int> defaultInHandHidden(InHandMethod method, const std::string& task) {
  if (isFactorized(method) || task == "target2") return {512, 512};
  return {512, 512, 512};
}

void checkInHandData(const TransitionSet& data, const std::string& what, const std::string& hand) {
  const std::string dims = "hand '" + data.hand + "', state " + std::to_string(data.state_dim) + ", action " +
                           std::to_string(data.action_dim);
  const auto& hands = inhandLayoutHands();
  if (std::find(hands.begin(), hands.end(), data.hand) == hands.end()) {
    std::string known;
    for (const auto& h : hands) known += (known.empty() ? "" : ", ") + h;
    throw Error(what + " is not in-hand data: " + dims + " (in-hand models exist for " + known + ")");
  }
  const InHandLayout& layout = inhandLayout(data.hand);
  if (data.state_dim != layout.stateDim() || data.action_dim != layout.action_dim) {
    throw Error(what + " is not in-hand data: " + dims + " (" + data.hand + " in-hand transitions have " +
                std::to_string(layout.stateDim()) + "-dimensional states, " + std::to_string(layout.hand_dim) + " " +
                layout.hand_state + " and the object, and " + std::to_string(layout.action_dim) +
                " actions; reach data have 15-dimensional fingertip states)");
  }
  if (!hand.empty() && data.hand != hand) {
    throw Error(what + " are " + data.hand + " in-hand data; this model is for '" + hand + "'");
  }
}

// ------------------------------------------------------------------ loss
torch::Tensor inhandMultiStepLoss(InHandNet& net, const torch::Tensor& s0_n, const torch::Tensor& actions,
                                  const torch::Tensor& targets_n, double discount, const torch::Tensor& velocity0_n,
                                  const torch::Tensor& dim_weights) {
  const int64_t horizon = actions.size(1);
  torch::Tensor s = s0_n, v = velocity0_n, total = torch::zeros({}, s0_n.options());
  double weights = 0, w = 1;
  for (int64_t t = 0; t < horizon; ++t) {
    const torch::Tensor next = net->forward(s, actions.select(1, t), v);  // on its own predictions
    if (net->velocity_input) v = next - s;
    s = next;
    const torch::Tensor sq = (s - targets_n.select(1, t)).pow(2);
    total = total + w * (dim_weights.defined() ? sq * dim_weights : sq).sum(1).mean();
    weights += w;
    w *= discount;
  }
  return total / weights;
}

// ------------------------------------------------------------------ learner
namespace {

struct Windows {
  torch::Tensor states_n, actions, next_n, next_m, starts;
  torch::Tensor velocity_n;  // per row: its state minus the episode's previous one (normalised), 0 at a start
};

Windows toWindows(const TransitionSet& d, const torch::Tensor& mean, const torch::Tensor& std_, int horizon) {
  const auto n = static_cast<int64_t>(d.size());
  Windows w;
  auto from = [&](const std::vector<float>& v, int dim) {
    return torch::from_blob(const_cast<float*>(v.data()), {n, dim}, torch::kFloat32).clone();
  };
  w.states_n = (from(d.states, d.state_dim) - mean) / std_;
  w.next_m = from(d.next_states, d.state_dim);
  w.next_n = (w.next_m - mean) / std_;
  w.actions = from(d.actions, d.action_dim);
  w.velocity_n = torch::zeros_like(w.states_n);
  if (n > 1) {
    std::vector<float> follows(n - 1);  // row i + 1 is the next step of row i's episode
    for (int64_t i = 1; i < n; ++i) {
      follows[i - 1] = d.episodes[i] == d.episodes[i - 1] && d.steps[i] == d.steps[i - 1] + 1 ? 1.f : 0.f;
    }
    w.velocity_n.slice(0, 1).copy_((w.states_n.slice(0, 1) - w.states_n.slice(0, 0, n - 1)) *
                                   torch::tensor(follows).unsqueeze(1));
  }
  std::vector<int64_t> starts;
  for (size_t s : windowStarts(d, horizon)) starts.push_back(static_cast<int64_t>(s));
  w.starts = torch::tensor(starts, torch::kInt64);
  return w;
}

torch::Tensor windowLoss(InHandNet& net, const Windows& w, const torch::Tensor& idx, int horizon, double discount,
                         const torch::Tensor& dim_weights) {
  const torch::Tensor rows = idx.unsqueeze(1) + torch::arange(horizon, torch::kInt64).unsqueeze(0);
  return inhandMultiStepLoss(net, w.states_n.index_select(0, idx), w.actions.index({rows}), w.next_n.index({rows}),
                             discount, w.velocity_n.index_select(0, idx), dim_weights);
}

}  // namespace

InHandLearner::InHandLearner(InHandMethod method, const std::string& task, const std::vector<int>& hidden,
                             const InternalModel* hand_model, const InHandTrainConfig& config, int frames_per_step,
                             const std::string& hand)
    : config_(config) {
  config_.validate();
  const InHandLayout& layout = inhandLayout(hand);
  info_.method = method;
  info_.task = task;
  info_.hand = hand;
  info_.state_dim = layout.stateDim();
  info_.action_dim = layout.action_dim;
  info_.frames_per_step = frames_per_step;
  info_.hidden = hidden;
  info_.residual = config_.residual;
  info_.velocity_input = config_.velocity_input;
  if (isFactorized(method)) {
    if (!hand_model) throw Error("method '" + inhandMethodName(method) + "' needs the pretrained hand model");
    checkInHandHandModel(*hand_model, frames_per_step, "the hand model", hand);
    info_.hand_model = hand_model->info().toJson();
  }
  torch::manual_seed(config_.seed);
  net_ = InHandNet(info_, hand_model ? &hand_model->info() : nullptr);
  if (net_->factorized) {  // a copy of the pretrained weights: the caller's model stays as it was
    torch::NoGradGuard no_grad;
    auto from = const_cast<InternalModel*>(hand_model)->net()->parameters();
    auto to = net_->hand->parameters();
    for (size_t i = 0; i < to.size(); ++i) to[i].copy_(from[i]);
  }
  makeOptimizer();
}

void InHandLearner::makeOptimizer() {
  // ours: the hand model is frozen, only the external model learns
  if (net_->factorized && info_.method == InHandMethod::kOurs) {
    for (auto& p : net_->hand->parameters()) p.set_requires_grad(false);
  }
  std::vector<torch::Tensor> trainable;
  for (auto& p : net_->parameters()) {
    if (p.requires_grad()) trainable.push_back(p);
  }
  optimizer_ = std::make_unique<torch::optim::Adam>(
      trainable, torch::optim::AdamOptions(config_.learning_rate).weight_decay(config_.weight_decay));
}

InHandTrainReport InHandLearner::train(const TransitionSet& all, bool renormalise,
                                       const InHandEpochCallback& on_epoch) {
  checkInHandData(all, "the training data", info_.hand);
  const InHandLayout& layout = info_.layout();
  const int sd = info_.state_dim;
  all.validate("in-hand training data");
  torch::set_num_threads(config_.threads);
  TransitionSet train_set, val_set;
  // the same episodes stay held out as the loop appends data (see splitByEpisodeStable)
  splitByEpisodeStable(all, config_.validation_fraction, config_.seed, &train_set, &val_set);
  if (train_set.size() == 0 || val_set.size() == 0) {
    throw Error("in-hand training data have too few episodes (" + std::to_string(all.size()) +
                " transitions) for a training/validation split");
  }
  sortByEpisodeStep(&train_set);
  sortByEpisodeStep(&val_set);
  if (info_.state_mean.empty() || renormalise) {
    const auto n = static_cast<int64_t>(train_set.size());
    const torch::Tensor s =
        torch::cat({torch::from_blob(train_set.states.data(), {n, sd}, torch::kFloat32),
                    torch::from_blob(train_set.next_states.data(), {n, sd}, torch::kFloat32)}, 0);
    const torch::Tensor mean = s.mean(0), std_ = s.std(0).clamp_min(1e-3);
    info_.state_mean.assign(mean.data_ptr<float>(), mean.data_ptr<float>() + sd);
    info_.state_std.assign(std_.data_ptr<float>(), std_.data_ptr<float>() + sd);
    if (info_.velocity_input) {
      // the spread of one step's change, floored at 2 % of the state's own (in-hand data: 6-18 %):
      // a dimension that hardly moves would otherwise amplify its predicted changes' noise
      const torch::Tensor change =
          torch::from_blob(train_set.next_states.data(), {n, sd}, torch::kFloat32) -
          torch::from_blob(train_set.states.data(), {n, sd}, torch::kFloat32);
      const torch::Tensor vstd = torch::max(torch::nan_to_num(change.std(0), 0.0), 0.02 * std_);  // one row: no spread
      info_.velocity_std.assign(vstd.data_ptr<float>(), vstd.data_ptr<float>() + sd);
    }
    setHandMaps(*net_, info_, info_.hand_model);
  }
  const torch::Tensor mean = torch::tensor(info_.state_mean), std_ = torch::tensor(info_.state_std);
  // windows need `horizon` steps inside one episode: shorter (dropped) episodes still give pairs to pddm
  const int h = config_.horizon;
  const Windows tr = toWindows(train_set, mean, std_, h), va = toWindows(val_set, mean, std_, h);
  const int pb = layout.position_begin, pe = pb + layout.position_dim;
  const int ob = layout.orientation_begin, oe = ob + layout.orientation_dim;
  const Windows va1 = h == 1 ? va : toWindows(val_set, mean, std_, 1);
  if (tr.starts.size(0) == 0) {
    throw Error("no window of " + std::to_string(h) + " consecutive steps in the in-hand training data");
  }
  torch::Tensor dim_weights;  // undefined when all are 1: the paper's loss, exactly
  if (config_.object_weight != 1.0) {
    dim_weights = torch::ones({sd});
    dim_weights.slice(0, pb, pe).fill_(config_.object_weight);
    dim_weights.slice(0, ob, oe).fill_(config_.object_weight);
  }

  const auto t0 = std::chrono::steady_clock::now();
  const int64_t n = tr.starts.size(0);
  std::vector<int64_t> order(n);
  double loss_sum = 0;
  InHandTrainReport r;
  r.epochs = 0;
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    net_->train();
    std::iota(order.begin(), order.end(), 0);
    std::mt19937_64 rng(config_.seed * 7919ULL + static_cast<std::uint64_t>(calls_) * 1000 + epoch);
    std::shuffle(order.begin(), order.end(), rng);
    const torch::Tensor perm = tr.starts.index_select(0, torch::tensor(order, torch::kInt64));
    loss_sum = 0;
    for (int64_t b = 0; b < n; b += config_.batch_size) {
      const torch::Tensor idx = perm.slice(0, b, std::min(n, b + config_.batch_size));
      optimizer_->zero_grad();
      torch::Tensor loss = windowLoss(net_, tr, idx, h, config_.discount, dim_weights);
      loss.backward();
      optimizer_->step();
      loss_sum += loss.item<double>() * static_cast<double>(idx.size(0));
    }
    r.train_loss = loss_sum / static_cast<double>(n);
    r.epochs = epoch + 1;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (on_epoch && !on_epoch(epoch + 1, config_.epochs, r.train_loss, elapsed)) {
      r.stopped = epoch + 1 < config_.epochs;
      break;
    }
  }
  ++calls_;
  net_->eval();
  torch::NoGradGuard no_grad;
  r.train_windows = n;
  r.validation_windows = va.starts.size(0);
  if (va.starts.size(0) > 0) {
    r.validation_loss = windowLoss(net_, va, va.starts, h, config_.discount, dim_weights).item<double>();
  }
  if (va1.starts.size(0) > 0) {
    const torch::Tensor idx = va1.starts;
    const torch::Tensor pred = net_->forward(va1.states_n.index_select(0, idx), va1.actions.index_select(0, idx),
                                             va1.velocity_n.index_select(0, idx)) *
                                   std_ +
                               mean;
    const torch::Tensor err = pred - va1.next_m.index_select(0, idx);
    r.validation_object_mae_m = err.slice(1, pb, pe).norm(2, 1).mean().item<double>();
    r.validation_axis_mae = err.slice(1, ob, oe).norm(2, 1).mean().item<double>();
    const torch::Tensor still = (va1.states_n.index_select(0, idx) * std_ + mean) - va1.next_m.index_select(0, idx);
    r.static_object_mae_m = still.slice(1, pb, pe).norm(2, 1).mean().item<double>();
    r.static_axis_mae = still.slice(1, ob, oe).norm(2, 1).mean().item<double>();
  }
  const Windows va7 = toWindows(val_set, mean, std_, 7);
  if (va7.starts.size(0) > 0) {
    const torch::Tensor idx = va7.starts;
    torch::Tensor s = va7.states_n.index_select(0, idx), v = va7.velocity_n.index_select(0, idx);
    for (int t = 0; t < 7; ++t) {
      const torch::Tensor next = net_->forward(s, va7.actions.index_select(0, idx + t), v);
      v = next - s;
      s = next;
    }
    const torch::Tensor last = va7.next_m.index_select(0, idx + 6);
    r.validation_axis_mae_h7 = ((s * std_ + mean) - last).slice(1, ob, oe).norm(2, 1).mean().item<double>();
    r.static_axis_mae_h7 =
        ((va7.states_n.index_select(0, idx) * std_ + mean) - last).slice(1, ob, oe).norm(2, 1).mean().item<double>();
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  info_.training = {{"epochs_per_call", config_.epochs},
                    {"calls", calls_},
                    {"batch_size", config_.batch_size},
                    {"learning_rate", config_.learning_rate},
                    {"horizon", h},
                    {"discount", config_.discount},
                    {"weight_decay", config_.weight_decay},
                    {"hand_frozen", info_.method == InHandMethod::kOurs},
                    {"velocity_input", info_.velocity_input},
                    {"object_weight", config_.object_weight},
                    {"train_loss", r.train_loss},
                    {"validation_loss", r.validation_loss},
                    {"validation_object_error_m", r.validation_object_mae_m},
                    {"validation_axis_error", r.validation_axis_mae},
                    {"static_axis_error", r.static_axis_mae},
                    {"validation_axis_error_h7", r.validation_axis_mae_h7},
                    {"static_axis_error_h7", r.static_axis_mae_h7}};
  info_.provenance["transitions"] = all.size();
  return r;
}

namespace {
std::string netBlob(InHandNet& net, torch::optim::Adam* opt) {
  torch::serialize::OutputArchive root, model;
  net->save(model);
  root.write("model", model);
  if (opt) detail::saveAdam(*opt, &root);
  std::ostringstream blob;
  root.save_to(blob);
  return blob.str();
}

void readNet(const std::string& blob, InHandNet& net, torch::optim::Adam* opt, const std::string& where) {
  try {
    torch::serialize::InputArchive root, model;
    root.load_from(blob.data(), blob.size());
    root.read("model", model);
    net->load(model);
    if (opt) detail::loadAdam(*opt, root);
  } catch (const c10::Error& e) {
    throw Error(where + ": the network does not match its header (" + std::string(e.what_without_backtrace()) + ")");
  }
}

// The layers of a saved model (its weights are then read from the blob); a
// factorized one takes its hand model's architecture from the info it records.
InHandNet rebuild(const InHandModelInfo& info) {
  if (!isFactorized(info.method)) return InHandNet(info, nullptr);
  const ModelInfo h = ModelInfo::fromJson(info.hand_model, "the recorded hand model");
  return InHandNet(info, &h);
}
}  // namespace

void InHandLearner::save(const std::string& path) {
  nlohmann::json header = {{"type", "inhand_checkpoint"}, {"info", info_.toJson()}, {"calls", calls_},
                           {"config",
                            {{"epochs", config_.epochs},
                             {"batch_size", config_.batch_size},
                             {"learning_rate", config_.learning_rate},
                             {"horizon", config_.horizon},
                             {"discount", config_.discount},
                             {"weight_decay", config_.weight_decay},
                             {"validation_fraction", config_.validation_fraction},
                             {"seed", config_.seed},
                             {"threads", config_.threads},
                             {"residual", config_.residual},
                             {"velocity_input", config_.velocity_input},
                             {"object_weight", config_.object_weight}}}};
  writeContainer(path, header, netBlob(net_, optimizer_.get()));
}

InHandLearner InHandLearner::restore(const std::string& path) {
  nlohmann::json h;
  std::string blob;
  readContainer(path, &h, &blob);
  if (h.value("type", "") != "inhand_checkpoint") throw Error(path + " is not an in-hand learner checkpoint");
  InHandLearner l;
  try {
    l.info_ = InHandModelInfo::fromJson(h.at("info"), path);
    const auto& c = h.at("config");
    l.config_.epochs = c.at("epochs");
    l.config_.batch_size = c.at("batch_size");
    l.config_.learning_rate = c.at("learning_rate");
    l.config_.horizon = c.at("horizon");
    l.config_.discount = c.at("discount");
    l.config_.weight_decay = c.at("weight_decay");
    l.config_.validation_fraction = c.at("validation_fraction");
    l.config_.seed = c.at("seed");
    l.config_.threads = c.at("threads");
    l.config_.residual = l.info_.residual;  // the net's, whatever the checkpoint's config says
    l.config_.velocity_input = l.info_.velocity_input;
    l.config_.object_weight = c.value("object_weight", 1.0);  // checkpoints from before it: the paper's 1
    l.calls_ = h.at("calls");
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": malformed in-hand checkpoint (" + e.what() + ")");
  }
  l.net_ = rebuild(l.info_);
  l.makeOptimizer();
  readNet(blob, l.net_, l.optimizer_.get(), path);
  return l;
}

void InHandLearner::saveModel(const std::string& path) {
  if (info_.state_mean.empty()) throw Error("the in-hand model has not been trained yet; nothing to save");
  writeContainer(path, info_.toJson(), netBlob(net_, nullptr));
}

LearnedInHandModel loadLearnedInHandModel(const std::string& path) {
  if (!fs::exists(path)) throw Error("in-hand model file " + path + " does not exist");
  nlohmann::json h;
  std::string blob;
  readContainer(path, &h, &blob);
  LearnedInHandModel m;
  m.info = InHandModelInfo::fromJson(h, path);
  m.net = rebuild(m.info);
  readNet(blob, m.net, nullptr, path);
  m.net->eval();
  return m;
}

torch::Tensor LearnedInHandModel::normalise(const torch::Tensor& s) const {
  return (s - torch::tensor(info.state_mean)) / torch::tensor(info.state_std);
}

torch::Tensor LearnedInHandModel::denormalise(const torch::Tensor& s_n) const {
  return s_n * torch::tensor(info.state_std) + torch::tensor(info.state_mean);
}

torch::Tensor LearnedInHandModel::predictNext(const torch::Tensor& states, const torch::Tensor& actions,
                                              const torch::Tensor& previous_states) {
  torch::NoGradGuard no_grad;
  const torch::Tensor s_n = normalise(states);
  const torch::Tensor v_n = previous_states.defined() ? s_n - normalise(previous_states) : torch::Tensor();
  return denormalise(net->forward(s_n, actions.clamp(-1.0, 1.0), v_n));
}

}  // namespace modex::learn

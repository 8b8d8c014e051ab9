#include "modex/learn/trainer.h"

#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <thread>

#include "modex/core/error.h"
#include "modex/core/threads.h"
#include "adam_io.h"

namespace fs = std::filesystem;

namespace modex::learn {

// ------------------------------------------------------------------ config
nlohmann::json TrainConfig::toJson() const {
  return {{"kind", modelKindName(kind)},
          {"hidden", hidden},
          {"epochs", epochs},
          {"batch_size", batch_size},
          {"learning_rate", learning_rate},
          {"horizon", horizon},
          {"discount", discount},
          {"validation_fraction", validation_fraction},
          {"plateau_patience", plateau_patience},
          {"plateau_factor", plateau_factor},
          {"early_stop_patience", early_stop_patience},
          {"seed", seed}};
}

TrainConfig TrainConfig::fromJson(const nlohmann::json& j) {
  TrainConfig c;
  if (j.contains("kind")) c.kind = parseModelKind(j["kind"].get<std::string>());
  c.hidden = j.value("hidden", c.hidden);
  c.epochs = j.value("epochs", c.epochs);
  c.batch_size = j.value("batch_size", c.batch_size);
  c.learning_rate = j.value("learning_rate", c.learning_rate);
  c.horizon = j.value("horizon", c.horizon);
  c.discount = j.value("discount", c.discount);
  c.validation_fraction = j.value("validation_fraction", c.validation_fraction);
  c.plateau_patience = j.value("plateau_patience", c.plateau_patience);
  c.plateau_factor = j.value("plateau_factor", c.plateau_factor);
  c.early_stop_patience = j.value("early_stop_patience", c.early_stop_patience);
  c.seed = j.value("seed", c.seed);
  return c;
}

TrainConfig defaultTrainConfig(ModelKind kind, Setting setting) {
  TrainConfig c;
  c.kind = kind;
  if (kind == ModelKind::kForward && setting == Setting::kQuasiStatic) c.hidden = {128, 256, 256, 256};
  c.epochs = setting == Setting::kQuasiStatic ? 300 : 100;
  return c;
}

void TrainConfig::validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("training configuration: " + what);
  };
  require(!hidden.empty(), "hidden must list at least one layer width");
  for (int h : hidden) require(h > 0 && h <= 65536, "hidden widths must be in [1, 65536]");
  require(epochs >= 1, "epochs must be >= 1");
  require(batch_size >= 1, "batch_size must be >= 1");
  require(learning_rate > 0 && std::isfinite(learning_rate), "learning_rate must be > 0");
  require(horizon >= 0 && horizon <= 1000, "horizon must be in [0, 1000] (0: the setting's default)");
  require(discount > 0 && discount <= 1, "discount must be in (0, 1]");
  require(validation_fraction > 0 && validation_fraction < 1, "validation_fraction must be in (0, 1)");
  require(plateau_factor > 0 && plateau_factor <= 1, "plateau_factor must be in (0, 1]");
  checkedThreadCount(threads, "training configuration: threads");
}

// ------------------------------------------------------------------ Adam state (adam_io.h)
namespace detail {
static std::string adamKey(const torch::Tensor& p) { return c10::guts::to_string(p.unsafeGetTensorImpl()); }

void saveAdam(torch::optim::Adam& opt, torch::serialize::OutputArchive* out) {
  const auto params = opt.param_groups()[0].params();
  for (size_t i = 0; i < params.size(); ++i) {
    const auto it = opt.state().find(adamKey(params[i]));
    if (it == opt.state().end()) continue;
    const auto& st = static_cast<const torch::optim::AdamParamState&>(*it->second);
    const std::string k = "adam_" + std::to_string(i);
    out->write(k + "_step", torch::tensor(st.step(), torch::kInt64));
    out->write(k + "_m", st.exp_avg());
    out->write(k + "_v", st.exp_avg_sq());
  }
}

void loadAdam(torch::optim::Adam& opt, torch::serialize::InputArchive& in) {
  const auto params = opt.param_groups()[0].params();
  for (size_t i = 0; i < params.size(); ++i) {
    const std::string k = "adam_" + std::to_string(i);
    torch::Tensor step, m, v;
    if (!in.try_read(k + "_step", step)) continue;
    in.read(k + "_m", m);
    in.read(k + "_v", v);
    auto st = std::make_unique<torch::optim::AdamParamState>();
    st->step(step.item<int64_t>());
    st->exp_avg(m.clone());
    st->exp_avg_sq(v.clone());
    opt.state()[adamKey(params[i])] = std::move(st);
  }
}

}  // namespace detail

// ------------------------------------------------------------------ data as tensors
namespace {
using detail::loadAdam;
using detail::saveAdam;


struct DataTensors {
  torch::Tensor states_n, actions, next_n, next_m;  // next_m: next states in metres
  torch::Tensor starts;                             // int64 rows where a window begins
};

DataTensors toTensors(const TransitionSet& d, const torch::Tensor& mean, const torch::Tensor& std_, int horizon) {
  const auto n = static_cast<int64_t>(d.size());
  DataTensors t;
  auto from = [&](const std::vector<float>& v, int dim) {
    return torch::from_blob(const_cast<float*>(v.data()), {n, dim}, torch::kFloat32).clone();
  };
  t.states_n = (from(d.states, d.state_dim) - mean) / std_;
  t.next_m = from(d.next_states, d.state_dim);
  t.next_n = (t.next_m - mean) / std_;
  t.actions = from(d.actions, d.action_dim);
  std::vector<int64_t> starts;
  for (size_t s : windowStarts(d, horizon)) starts.push_back(static_cast<int64_t>(s));
  t.starts = torch::tensor(starts, torch::kInt64);
  return t;
}

torch::Tensor windowRows(const torch::Tensor& starts, int horizon) {
  return starts.unsqueeze(1) + torch::arange(horizon, torch::kInt64).unsqueeze(0);  // [B, H]
}

torch::Tensor batchLoss(Mlp& net, ModelKind kind, const DataTensors& t, const torch::Tensor& idx, int horizon,
                        double discount) {
  if (kind == ModelKind::kInverse) {
    const torch::Tensor x = torch::cat({t.states_n.index_select(0, idx), t.next_n.index_select(0, idx)}, 1);
    return torch::l1_loss(net->forward(x), t.actions.index_select(0, idx));
  }
  const torch::Tensor rows = windowRows(idx, horizon);
  return multiStepLoss(net, t.states_n.index_select(0, idx), t.actions.index({rows}), t.next_n.index({rows}),
                       discount);
}

struct Quality {
  double loss = 0, mse_m2 = 0;
  std::vector<double> mae;
  long samples = 0;
};

Quality measure(Mlp& net, ModelKind kind, const DataTensors& t, int horizon, double discount,
                const torch::Tensor& mean, const torch::Tensor& std_) {
  torch::NoGradGuard no_grad;
  net->eval();
  Quality q;
  const int64_t n = t.starts.size(0);
  q.samples = n;
  if (n == 0) return q;
  double loss_sum = 0;
  torch::Tensor abs_sum;
  for (int64_t b = 0; b < n; b += 4096) {
    const torch::Tensor idx = t.starts.slice(0, b, std::min(n, b + 4096));
    const double w = static_cast<double>(idx.size(0));
    loss_sum += batchLoss(net, kind, t, idx, horizon, discount).item<double>() * w;
    torch::Tensor err;
    if (kind == ModelKind::kForward) {
      const torch::Tensor pred = net->forward(torch::cat({t.states_n.index_select(0, idx), t.actions.index_select(0, idx)}, 1));
      err = pred * std_ + mean - t.next_m.index_select(0, idx);
    } else {
      const torch::Tensor x = torch::cat({t.states_n.index_select(0, idx), t.next_n.index_select(0, idx)}, 1);
      err = net->forward(x).clamp(-1.0, 1.0) - t.actions.index_select(0, idx);
    }
    q.mse_m2 += (kind == ModelKind::kForward ? err.pow(2).mean() : err.abs().mean()).item<double>() * w;
    const torch::Tensor a = err.abs().sum(0);
    abs_sum = abs_sum.defined() ? abs_sum + a : a;
  }
  q.loss = loss_sum / n;
  q.mse_m2 /= n;
  const torch::Tensor mae = (abs_sum / static_cast<double>(n)).to(torch::kFloat64).contiguous();
  q.mae.assign(mae.data_ptr<double>(), mae.data_ptr<double>() + mae.numel());
  return q;
}

std::vector<torch::Tensor> copyParameters(Mlp& net) {
  std::vector<torch::Tensor> out;
  for (const auto& p : net->parameters()) out.push_back(p.detach().clone());
  return out;
}

void setParameters(Mlp& net, const std::vector<torch::Tensor>& values) {
  torch::NoGradGuard no_grad;
  auto params = net->parameters();
  for (size_t i = 0; i < params.size(); ++i) params[i].copy_(values[i]);
}

void setLearningRate(torch::optim::Adam& opt, double lr) {
  for (auto& group : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
}

// What must match for a checkpoint to belong to this training.
nlohmann::json fingerprint(const TransitionSet& d, const TrainConfig& c, bool fine_tune) {
  nlohmann::json j = c.toJson();
  j.erase("epochs");   // more epochs on resume is fine
  j.erase("threads");  // the same statistics on any thread count (DataParallelStep)
  j["hand"] = d.hand;
  j["setting"] = settingName(d.setting);
  j["transitions"] = d.size();
  j["fine_tune"] = fine_tune;
  return j;
}

// One optimiser step on a batch split across threads: each thread runs the loss and
// its backward pass on its share of the batch with a replica of the network (the
// calling thread with the network itself), the replicas' gradients are added into the
// network's, then one Adam step and the replicas take the new weights. Each share's
// loss is weighted by its size, so the summed gradient is the whole batch's mean
// gradient: the same statistics as one thread (up to float rounding), ~T times the
// arithmetic at once. Measured faster than torch's intra-op threads, whose GEMMs on
// 64-window batches are too small to split (docs/benchmarks.md, "Training").
class DataParallelStep {
 public:
  DataParallelStep(Mlp& net, int threads) : net_(net) {
    auto& layers = net->layers;
    const int64_t inputs = layers[0]->as<torch::nn::Linear>()->weight.size(1);
    std::vector<int> hidden;
    for (size_t i = 0; i + 1 < layers->size(); ++i) {
      hidden.push_back(static_cast<int>(layers[i]->as<torch::nn::Linear>()->weight.size(0)));
    }
    const int64_t outputs = layers[layers->size() - 1]->as<torch::nn::Linear>()->weight.size(0);
    for (int k = 1; k < threads; ++k) replicas_.push_back(Mlp(static_cast<int>(inputs), hidden, static_cast<int>(outputs)));
    syncReplicas();
  }

  // The batch's mean loss after the step; `loss_of` computes a share's mean loss.
  double step(torch::optim::Adam& opt, const torch::Tensor& idx,
              const std::function<torch::Tensor(Mlp&, const torch::Tensor&)>& loss_of) {
    const int64_t n = idx.size(0);
    const int64_t shares = std::min<int64_t>(static_cast<int64_t>(replicas_.size()) + 1, n);
    const int64_t per = (n + shares - 1) / shares;
    std::vector<double> losses(shares, 0.0);
    std::vector<std::exception_ptr> errors(shares);
    auto run = [&](int64_t k) {
      try {
        Mlp& m = k == 0 ? net_ : replicas_[k - 1];
        const torch::Tensor part = idx.slice(0, k * per, std::min(n, (k + 1) * per));
        if (part.size(0) == 0) return;
        const double w = static_cast<double>(part.size(0)) / static_cast<double>(n);
        torch::Tensor loss = loss_of(m, part);
        (loss * w).backward();
        losses[k] = loss.item<double>() * w;
      } catch (...) {
        errors[k] = std::current_exception();
      }
    };
    opt.zero_grad();
    for (auto& r : replicas_) r->zero_grad();
    std::vector<std::thread> workers;
    for (int64_t k = 1; k < shares; ++k) workers.emplace_back(run, k);
    run(0);
    for (auto& w : workers) w.join();
    for (auto& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    {
      torch::NoGradGuard no_grad;
      auto params = net_->parameters();
      for (int64_t k = 1; k < shares; ++k) {
        auto theirs = replicas_[k - 1]->parameters();
        for (size_t i = 0; i < params.size(); ++i) {
          if (theirs[i].grad().defined()) params[i].mutable_grad().add_(theirs[i].grad());
        }
      }
    }
    opt.step();
    syncReplicas();
    double sum = 0;
    for (double l : losses) sum += l;
    return sum;
  }

 private:
  void syncReplicas() {
    torch::NoGradGuard no_grad;
    auto mine = net_->parameters();
    for (auto& r : replicas_) {
      auto theirs = r->parameters();
      for (size_t i = 0; i < mine.size(); ++i) theirs[i].copy_(mine[i]);
    }
  }

  Mlp& net_;
  std::vector<Mlp> replicas_;
};

struct LoopState {
  int epoch = 0;
  double lr = 0;
  double best = INFINITY, plateau_best = INFINITY;
  int plateau_bad = 0, since_best = 0;
};

void saveCheckpoint(const std::string& path, const nlohmann::json& print, const LoopState& s, Mlp& net,
                    torch::optim::Adam& opt, const std::vector<torch::Tensor>& best,
                    const std::vector<EpochReport>& history) {
  torch::serialize::OutputArchive root, model;
  net->save(model);
  root.write("model", model);
  saveAdam(opt, &root);
  for (size_t i = 0; i < best.size(); ++i) root.write("best_" + std::to_string(i), best[i]);
  std::ostringstream blob;
  root.save_to(blob);
  nlohmann::json hist = nlohmann::json::array();
  for (const auto& h : history) {
    hist.push_back({h.epoch, h.train_loss, h.validation_loss, h.validation_mse_m2, h.learning_rate, h.samples});
  }
  writeContainer(path,
                 {{"type", "checkpoint"},
                  {"fingerprint", print},
                  {"epoch", s.epoch},
                  {"lr", s.lr},
                  {"best", s.best},
                  {"plateau_best", s.plateau_best},
                  {"plateau_bad", s.plateau_bad},
                  {"since_best", s.since_best},
                  {"history", hist}},
                 blob.str());
}

bool loadCheckpoint(const std::string& path, const nlohmann::json& print, LoopState* s, Mlp& net,
                    torch::optim::Adam& opt, std::vector<torch::Tensor>* best, std::vector<EpochReport>* history) {
  if (path.empty() || !fs::exists(path)) return false;
  nlohmann::json h;
  std::string blob;
  readContainer(path, &h, &blob);
  if (h.value("type", "") != "checkpoint") throw Error(path + " is not a training checkpoint");
  if (h["fingerprint"] != print) {
    throw Error("checkpoint " + path + " belongs to another training (" + h["fingerprint"].dump() +
                "); delete it or train to another output");
  }
  torch::serialize::InputArchive root, model;
  root.load_from(blob.data(), blob.size());
  root.read("model", model);
  net->load(model);
  loadAdam(opt, root);
  for (size_t i = 0; i < best->size(); ++i) root.read("best_" + std::to_string(i), (*best)[i]);
  s->epoch = h["epoch"];
  s->lr = h["lr"];
  s->best = h["best"].is_null() ? INFINITY : h["best"].get<double>();
  s->plateau_best = h["plateau_best"].is_null() ? INFINITY : h["plateau_best"].get<double>();
  s->plateau_bad = h["plateau_bad"];
  s->since_best = h["since_best"];
  for (const auto& e : h["history"]) {
    EpochReport r;
    r.epoch = e[0];
    r.train_loss = e[1];
    r.validation_loss = e[2];
    r.validation_mse_m2 = e[3];
    r.learning_rate = e[4];
    r.samples = e[5];
    history->push_back(r);
  }
  return true;
}

// The shared loop of train() and fineTune().
TrainResult runTraining(Mlp net, ModelInfo info, const TransitionSet& all, const TrainConfig& cfg,
                        const nlohmann::json& provenance, const EpochCallback& on_epoch, bool fine_tune) {
  cfg.validate();
  all.validate("training data");
  TransitionSet train_set, val_set;
  splitByEpisode(all, cfg.validation_fraction, cfg.seed, &train_set, &val_set);
  if (train_set.size() == 0 || val_set.size() == 0) {
    throw Error("training data has too few episodes (" + std::to_string(all.size()) +
                " transitions) for a training/validation split");
  }
  sortByEpisodeStep(&train_set);
  sortByEpisodeStep(&val_set);
  // cfg.threads are the batch's shares (DataParallelStep), each on one core: torch's own
  // intra-op threads stay at 1, and so do OpenBLAS's (threads of their own on top
  // oversubscribe the cores: MyoHand sequential at 2 intra-op threads, 1,467 windows/s
  // against 5,409 pinned)
  torch::set_num_threads(1);
  if (cfg.threads > 1) {
    using SetThreads = void (*)(int);
    if (auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(1);
  }

  if (info.state_mean.empty()) {  // a fresh model: normalise by the training split
    const auto n = static_cast<int64_t>(train_set.size());
    const torch::Tensor s = torch::cat(
        {torch::from_blob(train_set.states.data(), {n, all.state_dim}, torch::kFloat32),
         torch::from_blob(train_set.next_states.data(), {n, all.state_dim}, torch::kFloat32)}, 0);
    // a coordinate that never moves (a planar finger) must not divide by zero: at least 1 mm
    const torch::Tensor mean = s.mean(0), std_ = s.std(0).clamp_min(1e-3);
    info.state_mean.assign(mean.data_ptr<float>(), mean.data_ptr<float>() + all.state_dim);
    info.state_std.assign(std_.data_ptr<float>(), std_.data_ptr<float>() + all.state_dim);
  }
  const torch::Tensor mean = torch::tensor(info.state_mean), std_ = torch::tensor(info.state_std);
  const int horizon = cfg.kind == ModelKind::kForward ? cfg.effectiveHorizon(all.setting) : 1;
  const DataTensors tr = toTensors(train_set, mean, std_, horizon), va = toTensors(val_set, mean, std_, horizon);
  if (tr.starts.size(0) == 0 || va.starts.size(0) == 0) {
    throw Error("no window of " + std::to_string(horizon) + " consecutive steps in the training or validation data");
  }

  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(cfg.learning_rate));
  LoopState s;
  s.lr = cfg.learning_rate;
  std::vector<torch::Tensor> best = copyParameters(net);
  TrainResult result;
  const nlohmann::json print = fingerprint(all, cfg, fine_tune);
  if (cfg.resume && loadCheckpoint(cfg.checkpoint_path, print, &s, net, opt, &best, &result.history)) {
    result.resumed_from_epoch = s.epoch;
    setLearningRate(opt, s.lr);
  } else if (!cfg.checkpoint_path.empty() && fs::exists(cfg.checkpoint_path)) {
    fs::remove(cfg.checkpoint_path);
  }

  std::unique_ptr<DataParallelStep> parallel;
  if (cfg.threads > 1) parallel = std::make_unique<DataParallelStep>(net, cfg.threads);
  const auto loss_of = [&](Mlp& m, const torch::Tensor& part) {
    return batchLoss(m, cfg.kind, tr, part, horizon, cfg.discount);
  };
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t n = tr.starts.size(0);
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  bool stop = false;
  const int first_epoch = s.epoch;  // of this process: the ETA's rate is over the epochs it ran
  for (int epoch = s.epoch + 1; epoch <= cfg.epochs && !stop; ++epoch) {
    net->train();
    // the epoch's order depends on the epoch alone, so a resumed run sees the same batches
    std::iota(order.begin(), order.end(), 0);
    std::mt19937_64 rng(cfg.seed * 7919ULL + static_cast<std::uint64_t>(epoch));
    std::shuffle(order.begin(), order.end(), rng);
    const torch::Tensor perm = tr.starts.index_select(0, torch::tensor(order, torch::kInt64));
    double loss_sum = 0;
    for (int64_t b = 0; b < n; b += cfg.batch_size) {
      const torch::Tensor idx = perm.slice(0, b, std::min(n, b + cfg.batch_size));
      if (parallel) {
        loss_sum += parallel->step(opt, idx, loss_of) * idx.size(0);
        continue;
      }
      opt.zero_grad();
      torch::Tensor loss = batchLoss(net, cfg.kind, tr, idx, horizon, cfg.discount);
      loss.backward();
      opt.step();
      loss_sum += loss.item<double>() * idx.size(0);
    }
    const Quality v = measure(net, cfg.kind, va, horizon, cfg.discount, mean, std_);

    EpochReport r;
    r.epoch = epoch;
    r.epochs = cfg.epochs;
    r.train_loss = loss_sum / n;
    r.validation_loss = v.loss;
    r.validation_mse_m2 = v.mse_m2;
    r.samples = n;
    r.improved = v.loss < s.best;
    if (r.improved) {
      s.best = v.loss;
      s.since_best = 0;
      best = copyParameters(net);
    } else {
      ++s.since_best;
    }
    if (v.loss < s.plateau_best * (1 - 1e-4)) {  // ReduceLROnPlateau, relative threshold 1e-4
      s.plateau_best = v.loss;
      s.plateau_bad = 0;
    } else if (++s.plateau_bad > cfg.plateau_patience) {
      s.lr *= cfg.plateau_factor;
      setLearningRate(opt, s.lr);
      s.plateau_bad = 0;
    }
    r.learning_rate = s.lr;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.elapsed_s = elapsed;
    r.eta_s = elapsed / (epoch - first_epoch) * (cfg.epochs - epoch);
    s.epoch = epoch;
    result.history.push_back(r);
    if (s.since_best >= cfg.early_stop_patience) {
      stop = true;
      result.stopped_early = true;
    }
    if (!cfg.checkpoint_path.empty()) saveCheckpoint(cfg.checkpoint_path, print, s, net, opt, best, result.history);
    if (on_epoch) {
      r.net = net;
      if (!on_epoch(r)) stop = true;
      r.net = nullptr;  // the history keeps no reference to the training network
    }
  }
  result.epochs_run = s.epoch;
  setParameters(net, best);
  net->eval();

  const Quality v = measure(net, cfg.kind, va, horizon, cfg.discount, mean, std_);
  if (cfg.kind == ModelKind::kInverse) info.sigma.assign(v.mae.begin(), v.mae.end());
  info.training = cfg.toJson();
  info.training["horizon"] = horizon;
  info.training["epochs_run"] = result.epochs_run;
  info.training["stopped_early"] = result.stopped_early;
  info.training["fine_tune"] = fine_tune;
  info.training["final_learning_rate"] = s.lr;
  info.training["validation_loss"] = v.loss;
  info.training[cfg.kind == ModelKind::kForward ? "validation_mse_m2" : "validation_action_mae"] = v.mse_m2;
  info.training["train_samples"] = n;
  info.training["validation_samples"] = v.samples;
  info.provenance = provenance;
  info.provenance["transitions"] = all.size();
  info.provenance["train_transitions"] = train_set.size();
  info.provenance["validation_transitions"] = val_set.size();
  result.info = info;
  result.net = net;
  return result;
}

}  // namespace

torch::Tensor multiStepLoss(Mlp& net, const torch::Tensor& s0_n, const torch::Tensor& actions,
                            const torch::Tensor& targets_n, double discount) {
  // The loss of rolling net(cat(s, a_t)) out on its own predictions, with its gradient formed by
  // hand instead of by autograd (issue 18: at batch 64, autograd's per-operation cost and weight
  // gradients of inner dimension 64 are much of a training step). The backward pass goes through
  // the steps in reverse for the activations' gradients only, then forms each layer's weight
  // gradient for all steps in one GEMM of inner dimension H x B. The tensor returned has the
  // loss's value and, through a surrogate term, exactly these gradients for the net's
  // parameters, so callers scale and backpropagate it like any loss (test_learn checks it
  // against the plain rollout through autograd).
  const int64_t batch = actions.size(0), horizon = actions.size(1), action_dim = actions.size(2);
  const int64_t state_dim = s0_n.size(1);
  const size_t n = net->layers->size();
  std::vector<torch::nn::LinearImpl*> lin(n);
  for (size_t l = 0; l < n; ++l) lin[l] = net->layers[l]->as<torch::nn::Linear>();
  bool wants_grad = false;  // a frozen net, or a caller under NoGradGuard (validation), needs the value only
  for (const auto& p : net->parameters()) wants_grad = wants_grad || p.requires_grad();
  wants_grad = wants_grad && torch::GradMode::is_enabled();
  std::vector<float> step_weight(static_cast<size_t>(horizon));
  double weight_sum = 0, w = 1;
  for (auto& v : step_weight) {
    v = static_cast<float>(w);
    weight_sum += w;
    w *= discount;
  }

  torch::Tensor loss;
  std::vector<torch::Tensor> weight_grad(n), bias_grad(n);
  {
    torch::NoGradGuard by_hand;
    const auto opts = s0_n.options();
    const torch::Tensor w_state = lin[0]->weight.narrow(1, 0, state_dim);
    const torch::Tensor w_action = lin[0]->weight.narrow(1, state_dim, action_dim);
    const torch::Tensor acts = actions.transpose(0, 1).reshape({horizon * batch, action_dim});  // step-major
    // the first layer's action part and bias for all steps in one GEMM: [H, B, h1]
    const torch::Tensor action_part = torch::addmm(lin[0]->bias, acts, w_action.t()).view({horizon, batch, -1});
    // relu[l]: the input of layer l >= 1 (the ReLU of layer l-1's output) for every step
    std::vector<torch::Tensor> relu(n);
    for (size_t l = 1; l < n; ++l) relu[l] = torch::empty({horizon, batch, lin[l]->weight.size(1)}, opts);
    torch::Tensor pred = torch::empty({horizon, batch, state_dim}, opts);
    torch::Tensor s = s0_n;
    for (int64_t t = 0; t < horizon; ++t) {
      torch::Tensor out = n == 1 ? pred[t] : relu[1][t];
      torch::addmm_out(out, action_part[t], s, w_state.t());
      for (size_t l = 1; l < n; ++l) {
        relu[l][t].relu_();
        torch::Tensor next = l + 1 == n ? pred[t] : relu[l + 1][t];
        torch::addmm_out(next, lin[l]->bias, relu[l][t], lin[l]->weight.t());
      }
      s = pred[t];
    }
    const torch::Tensor weights = torch::tensor(step_weight, opts);
    const torch::Tensor diff = pred - targets_n.transpose(0, 1);  // [H, B, S]
    loss = (diff.pow(2).sum(2).mean(1) * weights).sum() / weight_sum;
    if (!wants_grad) return loss;

    // grad[l]: d loss / d (layer l's output) for every step
    std::vector<torch::Tensor> grad(n);
    for (size_t l = 0; l < n; ++l) grad[l] = torch::empty({horizon, batch, lin[l]->weight.size(0)}, opts);
    grad[n - 1].copy_(diff * (weights * static_cast<float>(2.0 / (weight_sum * batch))).view({horizon, 1, 1}));
    for (int64_t t = horizon - 1; t >= 0; --t) {
      for (size_t l = n - 1; l >= 1; --l) {
        torch::Tensor into = grad[l - 1][t];
        torch::mm_out(into, grad[l][t], lin[l]->weight);
        torch::threshold_backward_out(into, into, relu[l][t], 0);
      }
      if (t > 0) grad[n - 1][t - 1].add_(torch::mm(grad[0][t], w_state));  // s_t is step t-1's prediction
    }
    const torch::Tensor states = torch::cat({s0_n.unsqueeze(0), pred.narrow(0, 0, horizon - 1)}, 0)
                                     .view({horizon * batch, state_dim});  // s_t for every step
    for (size_t l = 0; l < n; ++l) {
      const torch::Tensor g = grad[l].view({horizon * batch, -1});
      bias_grad[l] = g.sum(0);
      weight_grad[l] = l == 0 ? torch::cat({g.t().mm(states), g.t().mm(acts)}, 1)
                              : g.t().mm(relu[l].view({horizon * batch, -1}));
    }
  }
  // value: the loss; gradient with respect to each parameter: the one formed above
  torch::Tensor surrogate = torch::zeros({}, s0_n.options());
  for (size_t l = 0; l < n; ++l) {
    if (lin[l]->weight.requires_grad()) surrogate = surrogate + (lin[l]->weight * weight_grad[l]).sum();
    if (lin[l]->bias.requires_grad()) surrogate = surrogate + (lin[l]->bias * bias_grad[l]).sum();
  }
  return loss + (surrogate - surrogate.detach());
}

TrainResult train(const TransitionSet& data, const TrainConfig& cfg, const nlohmann::json& provenance,
                  const EpochCallback& on_epoch) {
  cfg.validate();
  data.validate("training data");
  ModelInfo info;
  info.kind = cfg.kind;
  info.hand = data.hand;
  info.setting = data.setting;
  info.state_dim = data.state_dim;
  info.action_dim = data.action_dim;
  info.hidden = cfg.hidden;
  torch::manual_seed(cfg.seed);
  Mlp net(info.inputs(), info.hidden, info.outputs());
  return runTraining(net, info, data, cfg, provenance, on_epoch, false);
}

TrainResult fineTune(InternalModel& model, const TransitionSet& data, const TrainConfig& config,
                     const nlohmann::json& provenance, const EpochCallback& on_epoch) {
  const ModelInfo& src = model.info();
  if (data.hand != src.hand || data.state_dim != src.state_dim || data.action_dim != src.action_dim) {
    throw Error("fine-tuning data (hand '" + data.hand + "') do not match the model (hand '" + src.hand + "')");
  }
  if (data.setting != src.setting) {
    throw Error("fine-tuning data are " + settingName(data.setting) + " transitions; the model was trained on " +
                settingName(src.setting) + " ones (another step length: refused)");
  }
  TrainConfig cfg = config;
  cfg.kind = src.kind;
  cfg.hidden = src.hidden;
  Mlp net(src.inputs(), src.hidden, src.outputs());
  {
    torch::NoGradGuard no_grad;
    auto from = model.net()->parameters();
    auto to = net->parameters();
    for (size_t i = 0; i < to.size(); ++i) to[i].copy_(from[i]);
  }
  nlohmann::json prov = provenance;
  prov["fine_tuned_from"] = src.provenance;
  return runTraining(net, src, data, cfg, prov, on_epoch, true);
}

Evaluation evaluate(InternalModel& model, const TransitionSet& data, int horizon, double discount) {
  data.validate("evaluation data");
  TransitionSet sorted = data;
  sortByEpisodeStep(&sorted);
  const ModelInfo& info = model.info();
  const torch::Tensor mean = torch::tensor(info.state_mean), std_ = torch::tensor(info.state_std);
  const int h = info.kind == ModelKind::kForward ? horizon : 1;
  const DataTensors t = toTensors(sorted, mean, std_, h);
  Mlp net = model.net();
  const Quality q = measure(net, info.kind, t, h, discount, mean, std_);
  return {q.loss, q.mse_m2, q.mae, q.samples};
}

}  // namespace modex::learn

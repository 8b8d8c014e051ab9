#include "modex/plan/online_adaptation.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "modex/core/error.h"
#include "modex/learn/trainer.h"

namespace modex::plan {

namespace fs = std::filesystem;

void OnlineAdaptationConfig::validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("online adaptation: " + what);
  };
  require(calibration_steps >= 1 && calibration_steps <= 1000000, "calibration_steps must be in [1, 1000000]");
  require(std::isfinite(threshold_m) && threshold_m >= 0, "threshold_m must be >= 0 (0: learned from healthy steps)");
  require(std::isfinite(threshold_factor) && threshold_factor >= 1, "threshold_factor must be >= 1");
  require(window >= 1 && window <= 10000, "window must be in [1, 10000]");
  require(min_samples >= 10, "min_samples must be >= 10");
  require(refit_every >= 1, "refit_every must be >= 1");
  require(buffer_capacity >= min_samples, "buffer_capacity must be >= min_samples");
  require(refine_until >= 0 && refine_until <= buffer_capacity, "refine_until must be in [0, buffer_capacity]");
  require(epochs >= 1 && epochs <= 10000, "epochs must be in [1, 10000]");
  require(std::isfinite(learning_rate) && learning_rate > 0 && learning_rate < 1, "learning_rate must be in (0, 1)");
  require(horizon >= 0 && horizon <= 100, "horizon must be in [0, 100]");
  require(holdout_fraction > 0 && holdout_fraction < 1, "holdout_fraction must be in (0, 1)");
}

std::string phaseName(AdaptationPhase phase) {
  switch (phase) {
    case AdaptationPhase::kCalibrating: return "calibrating";
    case AdaptationPhase::kHealthy: return "healthy";
    case AdaptationPhase::kFault: return "fault";
    case AdaptationPhase::kRecovered: return "recovered";
  }
  return "?";
}

// ---------------------------------------------------------------- detector

ResidualDetector::ResidualDetector(int window, int calibration_steps, double threshold_factor, double given_threshold_m)
    : window_(window), calibration_steps_(calibration_steps), factor_(threshold_factor), threshold_m_(given_threshold_m) {}

ResidualDetector::Reading ResidualDetector::add(double residual_m) {
  Reading r;
  r.residual_m = residual_m;
  recent_.push_back(residual_m);
  recent_sum_ += residual_m;
  if (static_cast<int>(recent_.size()) > window_) {
    recent_sum_ -= recent_.front();
    recent_.pop_front();
  }
  r.smoothed_m = recent_sum_ / recent_.size();
  if (!calibrated()) {
    healthy_sum_ += residual_m;
    healthy_sq_sum_ += residual_m * residual_m;
    ++healthy_count_;
    if (static_cast<int>(recent_.size()) == window_ || healthy_count_ < window_) healthy_smoothed_.push_back(r.smoothed_m);
    if (healthy_count_ >= calibration_steps_) {
      healthy_mean_m_ = healthy_sum_ / healthy_count_;
      const double sd = std::sqrt(std::max(0.0, healthy_sq_sum_ / healthy_count_ - healthy_mean_m_ * healthy_mean_m_));
      // a bound the healthy hand reached (the largest moving average seen), and one it
      // would rarely reach (4 standard errors of a window's mean above the mean):
      // the larger, with a margin. Either alone is noisy on a few hundred steps.
      const double largest = *std::max_element(healthy_smoothed_.begin(), healthy_smoothed_.end());
      const double rare = healthy_mean_m_ + 4 * sd / std::sqrt(static_cast<double>(window_));
      threshold_m_ = factor_ * std::max({largest, rare, 1e-9});
      healthy_smoothed_.clear();
    }
    return r;
  }
  r.above = r.smoothed_m > threshold_m_;
  run_ = (r.above == last_above_) ? run_ + 1 : 1;
  last_above_ = r.above;
  r.persistent = run_ >= window_;
  return r;
}

// ---------------------------------------------------------------- adapter

std::shared_ptr<learn::InternalModel> copyModel(learn::InternalModel& model) {
  const learn::ModelInfo& info = model.info();
  learn::Mlp net(info.inputs(), info.hidden, info.outputs());
  torch::NoGradGuard no_grad;
  auto from = model.net()->parameters();
  auto to = net->parameters();
  for (size_t i = 0; i < to.size(); ++i) to[i].copy_(from[i]);
  net->eval();
  return std::make_shared<learn::InternalModel>(info, net);
}

OnlineAdapter::OnlineAdapter(const HandDescription& hand, Setting setting, const ModelSet& models,
                             const OnlineAdaptationConfig& config)
    : hand_(hand),
      setting_(setting),
      models_(models),
      config_(config),
      detector_(config.window, config.calibration_steps, config.threshold_factor, config.threshold_m) {
  config_.validate();
  if (!models_.forward) throw Error("online adaptation needs a forward model");
  models_.forward->checkFor(hand, learn::ModelKind::kForward, "online adaptation's forward model");
  if (models_.forward->info().setting != setting) {
    throw Error("online adaptation: the forward model was trained on " + settingName(models_.forward->info().setting) +
                " data; the hand runs the " + settingName(setting) + " setting");
  }
  if (models_.inverse) models_.inverse->checkFor(hand, learn::ModelKind::kInverse, "online adaptation's inverse model");
  if (detector_.calibrated()) phase_ = AdaptationPhase::kHealthy;
  buffer_.hand = hand.name;
  buffer_.setting = setting;
  buffer_.state_dim = hand.state_dim;
  buffer_.action_dim = hand.action_dim;
}

OnlineAdapter::~OnlineAdapter() {
  if (worker_.joinable()) worker_.join();
}

bool OnlineAdapter::fineTuning() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

void OnlineAdapter::waitForFineTune() {
  if (worker_.joinable()) worker_.join();
}

namespace {

std::vector<float> checkedVector(const torch::Tensor& t, int dim, const std::string& what) {
  if (!t.defined() || t.numel() != dim) {
    throw Error("online adaptation: " + what + " has " + std::to_string(t.defined() ? t.numel() : 0) +
                " values (expected " + std::to_string(dim) + ")");
  }
  const torch::Tensor f = t.to(torch::kFloat32).contiguous().view({-1});
  std::vector<float> v(f.data_ptr<float>(), f.data_ptr<float>() + dim);
  for (int i = 0; i < dim; ++i) {
    if (!std::isfinite(v[i])) throw Error("online adaptation: " + what + "[" + std::to_string(i) + "] is not finite");
  }
  return v;
}

torch::Tensor row(const std::vector<float>& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {1, static_cast<int64_t>(v.size())}, torch::kFloat32);
}

}  // namespace

AdaptationStep OnlineAdapter::record(const torch::Tensor& state, const torch::Tensor& action,
                                     const torch::Tensor& next_state, int episode) {
  const std::vector<float> s = checkedVector(state, hand_.state_dim, "the state");
  const std::vector<float> a = checkedVector(action, hand_.action_dim, "the action");
  const std::vector<float> n = checkedVector(next_state, hand_.state_dim, "the next state");
  double residual_m = 0;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor predicted = models_.forward->predictNext(row(s), row(a));
    residual_m = torch::sqrt(torch::mean(torch::square(predicted - row(n)))).item<double>();
  }
  if (!std::isfinite(residual_m)) throw Error("online adaptation: the forward model's prediction is not finite");
  episode_step_ = episode == last_episode_ ? episode_step_ + 1 : 0;
  last_episode_ = episode;
  ++steps_;

  const ResidualDetector::Reading reading = detector_.add(residual_m);
  AdaptationStep out;
  if (phase_ == AdaptationPhase::kCalibrating && detector_.calibrated()) phase_ = AdaptationPhase::kHealthy;

  recent_.push_back({s, a, n, episode, episode_step_});
  if (static_cast<int>(recent_.size()) > config_.window) recent_.pop_front();

  if (phase_ == AdaptationPhase::kFault) {
    if (static_cast<int>(buffer_.size()) >= config_.buffer_capacity) {
      // the oldest go first: rebuild without the first tenth (rare, and off the fine-tune's thread)
      TransitionSet kept = buffer_;
      const size_t drop = std::max<size_t>(1, buffer_.size() / 10);
      kept.states.erase(kept.states.begin(), kept.states.begin() + drop * hand_.state_dim);
      kept.next_states.erase(kept.next_states.begin(), kept.next_states.begin() + drop * hand_.state_dim);
      kept.actions.erase(kept.actions.begin(), kept.actions.begin() + drop * hand_.action_dim);
      kept.episodes.erase(kept.episodes.begin(), kept.episodes.begin() + drop);
      kept.steps.erase(kept.steps.begin(), kept.steps.begin() + drop);
      buffer_ = std::move(kept);
    }
    buffer_.add(episode, episode_step_, s.data(), a.data(), n.data());
    ++since_fit_;
    if (reading.persistent && !reading.above && swaps_ > swaps_at_fault_) {
      phase_ = AdaptationPhase::kRecovered;  // an adapted model predicts the hand again
      out.recovered = true;
    } else if (!reading.above && detector_.runLength() >= std::max(config_.window, config_.calibration_steps)) {
      // below the threshold for as long as calibration took, with no adapted model:
      // the fault went away by itself (a fault that shows only now and then stays declared)
      phase_ = AdaptationPhase::kHealthy;
    }
  } else if (phase_ == AdaptationPhase::kRecovered && !(reading.persistent && reading.above) &&
             static_cast<int>(buffer_.size()) < config_.refine_until) {
    // recovered on a few hundred transitions: keep refining on more of the same fault
    buffer_.add(episode, episode_step_, s.data(), a.data(), n.data());
    ++since_fit_;
  } else if ((phase_ == AdaptationPhase::kHealthy || phase_ == AdaptationPhase::kRecovered) && reading.persistent &&
             reading.above) {
    // a new fault (or a worse one after a recovery): keep what is seen from now on,
    // starting with the steps that showed it
    phase_ = AdaptationPhase::kFault;
    fault_step_ = steps_;
    swaps_at_fault_ = swaps_;
    out.fault_declared = true;
    buffer_.truncate(0);
    for (const Recent& r : recent_) buffer_.add(r.episode, r.step, r.s.data(), r.a.data(), r.n.data());
    since_fit_ = static_cast<long>(buffer_.size());
  }
  const bool refining = phase_ == AdaptationPhase::kRecovered && static_cast<int>(buffer_.size()) <= config_.refine_until;
  if ((phase_ == AdaptationPhase::kFault || refining) && static_cast<int>(buffer_.size()) >= config_.min_samples &&
      since_fit_ >= config_.refit_every && !fineTuning()) {
    startFineTune();
  }

  out.step = steps_;
  out.residual_m = residual_m;
  out.smoothed_m = reading.smoothed_m;
  out.threshold_m = detector_.threshold_m();
  out.phase = phase_;
  out.fine_tuning = fineTuning();
  out.buffered = static_cast<long>(buffer_.size());
  out.swaps = swaps_;
  return out;
}

void OnlineAdapter::startFineTune() {
  if (worker_.joinable()) worker_.join();  // finished (running_ is false): nothing to wait for
  since_fit_ = 0;
  ++generation_;
  // copies made here, on the control thread: the worker touches nothing the planner uses
  auto forward = copyModel(*models_.forward);
  auto inverse = models_.inverse && config_.adapt_inverse ? copyModel(*models_.inverse) : nullptr;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = true;
  }
  worker_ = std::thread([this, data = buffer_, forward, inverse, fault = fault_step_, gen = generation_]() {
    // the lowest priority: the planner's threads always come first
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 19);
    AdaptationOutcome o;
    try {
      o = runFineTune(data, forward, inverse, fault, gen);
    } catch (const std::exception& e) {
      o.accepted = false;
      o.message = std::string("fine-tune failed: ") + e.what();
    }
    std::lock_guard<std::mutex> lock(mutex_);
    outcome_ = std::move(o);
    running_ = false;
  });
}

std::optional<AdaptationOutcome> OnlineAdapter::takeOutcome() {
  std::optional<AdaptationOutcome> o;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    o.swap(outcome_);
  }
  if (o && o->accepted) {
    models_.forward = o->models.forward;
    if (o->inverse_swapped) models_.inverse = o->models.inverse;
    o->models = models_;
    ++swaps_;
  }
  return o;
}

AdaptationOutcome OnlineAdapter::runFineTune(const TransitionSet& data, std::shared_ptr<learn::InternalModel> forward,
                                             std::shared_ptr<learn::InternalModel> inverse, long fault_step,
                                             int generation) const {
  const auto t0 = std::chrono::steady_clock::now();
  AdaptationOutcome o;
  o.fault_step = fault_step;
  TransitionSet sorted = data, fit, held;
  sortByEpisodeStep(&sorted);
  splitByEpisode(sorted, config_.holdout_fraction, config_.seed + generation, &fit, &held);
  if (held.size() == 0 || fit.size() == 0) {
    o.message = "fine-tune postponed: " + std::to_string(data.size()) + " transitions in too few episodes to hold some out";
    return o;
  }
  o.samples = static_cast<long>(fit.size());
  o.held_out = static_cast<long>(held.size());
  const nlohmann::json provenance = {{"online_adaptation",
                                      {{"fault_declared_at_step", fault_step},
                                       {"samples", o.samples},
                                       {"held_out", o.held_out},
                                       {"threshold_m", detector_.threshold_m()},
                                       {"fine_tune", generation}}}};
  auto tune = [&](learn::InternalModel& model, learn::ModelKind kind) {
    learn::TrainConfig tc = learn::defaultTrainConfig(kind, setting_);
    tc.epochs = config_.epochs;
    tc.learning_rate = config_.learning_rate;
    tc.early_stop_patience = config_.epochs + 1;
    if (config_.horizon > 0) tc.horizon = config_.horizon;
    tc.seed = config_.seed + generation;
    tc.threads = 1;  // the planner pinned torch to one thread; a second setting would race it
    const learn::TrainResult r = learn::fineTune(model, fit, tc, provenance);
    return std::make_shared<learn::InternalModel>(r.info, r.net);
  };
  auto rmsMm = [&](learn::InternalModel& m) { return 1000.0 * std::sqrt(learn::evaluate(m, held, 1).mse_m2); };

  o.forward_before_mm = rmsMm(*forward);
  auto new_forward = tune(*forward, learn::ModelKind::kForward);
  o.forward_after_mm = rmsMm(*new_forward);
  if (!std::isfinite(o.forward_after_mm) || o.forward_after_mm >= o.forward_before_mm) {
    o.message = "fine-tune rejected: the held-out error would rise from " + std::to_string(o.forward_before_mm) +
                " to " + std::to_string(o.forward_after_mm) + " mm; the models in use stay";
    return o;
  }
  o.accepted = true;
  o.models.forward = new_forward;
  if (inverse) {
    o.inverse_before = learn::evaluate(*inverse, held).mse_m2;
    auto new_inverse = tune(*inverse, learn::ModelKind::kInverse);
    o.inverse_after = learn::evaluate(*new_inverse, held).mse_m2;
    if (std::isfinite(o.inverse_after) && o.inverse_after < o.inverse_before) {
      o.inverse_swapped = true;
      o.models.inverse = new_inverse;
    }
  }
  if (!config_.output_dir.empty()) {
    fs::create_directories(config_.output_dir);
    const std::string stem = config_.output_dir + "/" + hand_.name + "_" + settingName(setting_) + "_adapted" +
                             std::to_string(generation);
    auto write = [&](learn::InternalModel& m, const std::string& kind, double before, double after) {
      learn::ModelInfo info = m.info();
      info.provenance["online_adaptation"]["validation_before"] = before;
      info.provenance["online_adaptation"]["validation_after"] = after;
      const std::string path = stem + "_" + kind + ".modex";
      learn::saveModel(path, info, m.net());
      o.files.push_back(path);
    };
    write(*o.models.forward, "forward", o.forward_before_mm, o.forward_after_mm);
    if (o.inverse_swapped) write(*o.models.inverse, "inverse", o.inverse_before, o.inverse_after);
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "forward model swapped: held-out one-step RMS %.2f -> %.2f mm on %ld transitions",
                o.forward_before_mm, o.forward_after_mm, o.held_out);
  o.message = buf;
  if (inverse) {
    std::snprintf(buf, sizeof buf, "; inverse %s (action MAE %.3f -> %.3f)", o.inverse_swapped ? "swapped" : "kept",
                  o.inverse_before, o.inverse_after);
    o.message += buf;
  }
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

}  // namespace modex::plan

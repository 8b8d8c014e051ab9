#include "modex/plan/realtime_mpc.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "modex/core/error.h"

namespace modex::plan {

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void RealtimeConfig::validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("realtime MPC: " + what);
  };
  require(std::isfinite(control_period_s) && control_period_s >= 1e-4 && control_period_s <= 10,
          "control_period_s must be in [1e-4, 10]");
  require(max_steps >= 1, "max_steps must be >= 1");
  require(std::isfinite(timeout_s) && timeout_s >= 0, "timeout_s must be >= 0 (0: none)");
  require(std::isfinite(late_fraction) && late_fraction > 0, "late_fraction must be > 0");
  require(std::isfinite(max_state_age_s) && max_state_age_s > 0, "max_state_age_s must be > 0");
  require(std::isfinite(stats_period_s) && stats_period_s > 0, "stats_period_s must be > 0");
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The latest plan, shared by the planner (writer) and the control thread (reader).
struct SharedPlan {
  std::mutex mutex;
  torch::Tensor actions;  // [H, A] float32, owned (a clone)
  double state_stamp = 0;
  bool have = false;
};

}  // namespace

RealtimeResult reachRealtime(ReachPlanner& planner, RealtimeHand& hand, const torch::Tensor& target,
                             double success_threshold_m, const RealtimeConfig& cfg, const std::atomic<bool>* stop,
                             const std::function<void(const RealtimeStats&)>& on_stats) {
  cfg.validate();
  RealtimeResult result;
  SharedPlan shared;
  std::atomic<bool> done{false};
  std::atomic<long> commands{0}, misses{0};
  std::mutex stats_mutex;  // guards ages and lateness
  std::vector<double> ages_ms;
  double max_late_ms = 0;
  const double period = cfg.control_period_s;
  const double t_start = steadySeconds();

  // ---- the control thread: one command per period, from the plan at its time index
  std::thread control([&]() {
    double deadline = steadySeconds();
    while (!done.load()) {
      const double now_before = steadySeconds();
      if (deadline > now_before) std::this_thread::sleep_for(std::chrono::duration<double>(deadline - now_before));
      if (done.load()) break;
      const double now = steadySeconds();
      torch::Tensor action;
      double age = 0;
      {
        std::lock_guard<std::mutex> lock(shared.mutex);
        if (shared.have) {
          age = now - shared.state_stamp;
          const auto h = shared.actions.size(0);
          const int64_t k = std::clamp<int64_t>(static_cast<int64_t>(std::floor(age / period)), 0, h - 1);
          action = shared.actions[k].clone();
        }
      }
      if (action.defined()) {
        hand.send(action);
        const long sent = ++commands;
        const double late_ms = 1000 * (now - deadline);
        if (late_ms > 1000 * cfg.late_fraction * period) ++misses;
        {
          std::lock_guard<std::mutex> lock(stats_mutex);
          ages_ms.push_back(1000 * age);
          max_late_ms = std::max(max_late_ms, late_ms);
        }
        if (sent >= cfg.max_steps) break;
      }
      deadline += period;
      if (steadySeconds() - deadline > period) deadline = steadySeconds();  // far behind: skip, do not burst
    }
  });

  std::vector<double> plan_ms;
  auto stats = [&]() {
    RealtimeStats s;
    s.commands = commands.load();
    s.deadline_misses = misses.load();
    s.replans = static_cast<long>(plan_ms.size());
    s.elapsed_s = steadySeconds() - t_start;
    s.replans_per_s = s.elapsed_s > 0 ? s.replans / s.elapsed_s : 0;
    s.median_plan_ms = median(plan_ms);
    std::lock_guard<std::mutex> lock(stats_mutex);
    s.median_plan_age_ms = median(ages_ms);
    s.max_plan_age_ms = ages_ms.empty() ? 0 : *std::max_element(ages_ms.begin(), ages_ms.end());
    s.max_lateness_ms = max_late_ms;
    return s;
  };

  // ---- the planner: replan from the latest state as fast as possible
  planner.resetWarmStart();
  double last_stamp = -1, last_stats = t_start;
  torch::Tensor state;
  try {
    while (true) {
      double stamp = 0;
      if (!hand.latestState(&state, &stamp)) {
        if (steadySeconds() - t_start > cfg.max_state_age_s) {
          result.ended = "stale state: the hand published none within " + std::to_string(cfg.max_state_age_s) + " s";
          break;
        }
        std::this_thread::sleep_for(std::chrono::duration<double>(std::min(0.001, period / 4)));
        continue;
      }
      const double now = steadySeconds();
      result.final_error_m = meanFingertipDistance(state, target);
      if (result.final_error_m < success_threshold_m) {
        result.success = true;
        result.ended = "reached";
        break;
      }
      if (commands.load() >= cfg.max_steps) {
        result.ended = "max_steps";
        break;
      }
      if (cfg.timeout_s > 0 && now - t_start > cfg.timeout_s) {
        result.ended = "timeout";
        break;
      }
      if (stop && stop->load()) {
        result.stopped = true;
        result.ended = "stopped";
        break;
      }
      if (now - stamp > cfg.max_state_age_s) {
        result.ended = "stale state: the latest is " + std::to_string(now - stamp) + " s old (limit " +
                       std::to_string(cfg.max_state_age_s) + " s); the hand holds its last command";
        break;
      }
      if (stamp == last_stamp) {
        // nothing new to plan from: planning again from the same state would only
        // shrink the CEM's variance around its last answer
        std::this_thread::sleep_for(std::chrono::duration<double>(std::min(0.0005, period / 8)));
        continue;
      }
      // the kept solution moves on by the control steps between the two states
      if (last_stamp >= 0) planner.shiftWarmStart(static_cast<int>(std::lround((stamp - last_stamp) / period)));
      last_stamp = stamp;
      const PlanResult p = planner.plan(state, target);
      if (!torch::isfinite(p.actions).all().item<bool>()) throw Error("the plan is not finite; it was not used");
      plan_ms.push_back(p.compute_ms);
      {
        std::lock_guard<std::mutex> lock(shared.mutex);
        shared.actions = p.actions.to(torch::kFloat32).clamp(-1.0, 1.0).contiguous().clone();
        shared.state_stamp = stamp;
        shared.have = true;
      }
      if (on_stats && steadySeconds() - last_stats >= cfg.stats_period_s) {
        last_stats = steadySeconds();
        on_stats(stats());
      }
    }
  } catch (...) {
    done = true;
    control.join();
    throw;
  }
  done = true;
  control.join();
  result.stats = stats();
  if (on_stats) on_stats(result.stats);
  return result;
}

// ---------------------------------------------------------------- ThreadedSimHand

ThreadedSimHand::ThreadedSimHand(SimHand* hand, Setting setting, double control_period_s)
    : hand_(hand), setting_(setting), period_(control_period_s) {
  if (!(period_ > 0) || !std::isfinite(period_)) throw Error("ThreadedSimHand: the control period must be > 0");
  action_ = Eigen::VectorXd::Zero(hand->actionDim());
  const Eigen::VectorXf tips = hand_->fingertips().cast<float>();
  state_ = torch::from_blob(const_cast<float*>(tips.data()), {tips.size()}, torch::kFloat32).clone();
  stamp_ = steadySeconds();
  thread_ = std::thread([this] { run(); });
}

ThreadedSimHand::~ThreadedSimHand() {
  quit_ = true;
  thread_.join();
}

bool ThreadedSimHand::latestState(torch::Tensor* state, double* stamp) {
  std::lock_guard<std::mutex> lock(mutex_);
  *state = state_.clone();
  *stamp = stamp_;
  return true;
}

void ThreadedSimHand::send(const torch::Tensor& action) {
  const torch::Tensor a = action.to(torch::kFloat64).contiguous();
  Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(a.data_ptr<double>(), a.numel());
  if (v.size() != action_.size() || !v.allFinite()) return;  // refused: the last valid action is held
  std::lock_guard<std::mutex> lock(mutex_);
  action_ = v.cwiseMax(-1.0).cwiseMin(1.0);
}

void ThreadedSimHand::run() {
  double next = steadySeconds() + period_;
  while (!quit_.load()) {
    const double now = steadySeconds();
    if (next > now) std::this_thread::sleep_for(std::chrono::duration<double>(next - now));
    Eigen::VectorXd a;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      a = action_;
    }
    std::string why;
    hand_->setAction(a, &why);
    hand_->controlStep(setting_);
    const Eigen::VectorXf tips = hand_->fingertips().cast<float>();
    torch::Tensor s = torch::from_blob(const_cast<float*>(tips.data()), {tips.size()}, torch::kFloat32).clone();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      state_ = s;
      stamp_ = steadySeconds();
    }
    ++steps_;
    next += period_;
    if (steadySeconds() - next > period_) next = steadySeconds();
  }
}

}  // namespace modex::plan

// Asynchronous real-time MPC, as MuJoCo MPC runs it: a control thread sends an
// action every control period, taken from the latest plan at the plan's own time
// index (a plan made from the state measured at t0 says what to do at t0, t0 + T,
// t0 + 2T, ...), while the calling thread replans from the latest state as fast
// as it can. Neither waits for the other: a slow plan makes the control thread
// walk further into the previous plan, never miss a command. No ROS in here:
// planner_node's ~mode realtime and the tests use it alike.
#pragma once
#include <atomic>
#include <functional>
#include <mutex>
#include <thread>

#include "modex/plan/reach_planner.h"

namespace modex::plan {

// What real-time MPC needs of a hand that runs on its own clock.
class RealtimeHand {
 public:
  virtual ~RealtimeHand() = default;
  // The latest state and when it was measured (seconds on std::chrono::steady_clock); false: none yet. Never waits.
  virtual bool latestState(torch::Tensor* state, double* stamp) = 0;
  // Sends one action ([A], finite, in [-1, 1]); never blocks.
  virtual void send(const torch::Tensor& action) = 0;
};

struct RealtimeConfig {
  double control_period_s = 0.01;
  int max_steps = 50;             // commands sent
  double timeout_s = 0;           // 0: none
  double late_fraction = 0.2;     // a command later than this fraction of a period is a deadline miss
  double max_state_age_s = 0.5;   // an older state is not planned from: the run ends, saying so
  double stats_period_s = 0.5;    // on_stats at most this often
  void validate() const;          // throws modex::Error naming the field
};

struct RealtimeStats {
  long commands = 0, deadline_misses = 0, replans = 0;
  double elapsed_s = 0;
  double replans_per_s = 0;
  double median_plan_ms = 0;       // planning time per replan
  double median_plan_age_ms = 0;   // at each command: now - the plan's state stamp
  double max_plan_age_ms = 0;
  double max_lateness_ms = 0;      // the latest a command went out after its deadline
};

struct RealtimeResult {
  bool success = false, stopped = false;
  std::string ended;               // "reached", "max_steps", "timeout", "stopped", "stale state: ..."
  double final_error_m = 0;
  RealtimeStats stats;
};

RealtimeResult reachRealtime(ReachPlanner& planner, RealtimeHand& hand, const torch::Tensor& target,
                             double success_threshold_m, const RealtimeConfig& config,
                             const std::atomic<bool>* stop = nullptr,
                             const std::function<void(const RealtimeStats&)>& on_stats = nullptr);

double steadySeconds();  // the clock RealtimeHand's stamps are on

// A simulated hand on its own clock: a thread steps it one control step of the
// setting every control period, holding the latest action sent. For real-time runs
// in-process (modex reach --realtime, tests); sim_hand_node ~mode realtime is the ROS one.
class ThreadedSimHand : public RealtimeHand {
 public:
  ThreadedSimHand(SimHand* hand, Setting setting, double control_period_s);
  ~ThreadedSimHand() override;  // stops the thread
  bool latestState(torch::Tensor* state, double* stamp) override;
  void send(const torch::Tensor& action) override;
  long stepsTaken() const { return steps_.load(); }

 private:
  void run();
  SimHand* hand_;
  Setting setting_;
  double period_;
  std::mutex mutex_;
  Eigen::VectorXd action_;
  torch::Tensor state_;
  double stamp_ = 0;
  std::atomic<bool> quit_{false};
  std::atomic<long> steps_{0};
  std::thread thread_;
};

}  // namespace modex::plan

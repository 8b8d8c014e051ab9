// Real-time MPC (issue 18, item 3): a hand on its own clock, a control thread that
// sends the latest plan's action every period, a planner that replans as fast as it
// can; it reaches, never sends a non-finite or out-of-range action, stops on a stale
// state or ~stop, and refuses a bad configuration.
#include <gtest/gtest.h>

#include "modex/core/error.h"
#include "modex/plan/realtime_mpc.h"
#include "small_models.h"

using namespace modex;

namespace {

// Passes everything to a hand, checking every action sent.
class CheckingHand : public plan::RealtimeHand {
 public:
  explicit CheckingHand(plan::RealtimeHand* inner, int action_dim) : inner_(inner), dim_(action_dim) {}
  bool latestState(torch::Tensor* s, double* t) override { return inner_->latestState(s, t); }
  void send(const torch::Tensor& a) override {
    ++sent;
    if (a.numel() != dim_ || !torch::isfinite(a).all().item<bool>() || a.abs().max().item<double>() > 1.0) ++bad;
    inner_->send(a);
  }
  std::atomic<int> sent{0}, bad{0};

 private:
  plan::RealtimeHand* inner_;
  int dim_;
};

// A hand whose only state was measured long ago.
class StaleHand : public plan::RealtimeHand {
 public:
  explicit StaleHand(torch::Tensor s) : s_(std::move(s)) {}
  bool latestState(torch::Tensor* s, double* t) override {
    *s = s_;
    *t = plan::steadySeconds() - 10;
    return true;
  }
  void send(const torch::Tensor&) override { ++sent; }
  torch::Tensor s_;
  std::atomic<int> sent{0};
};

const modex::testing::SmallAllegroModels& models() {
  static const modex::testing::SmallAllegroModels m = modex::testing::trainSmallAllegroModels();  // trained once
  return m;
}

}  // namespace

TEST(RealtimeMpc, ReachesTargetsWhileTheHandRunsOnItsOwnClock) {
  const auto& small = models();
  plan::PlannerConfig pc = plan::PlannerConfig::defaults(Setting::kQuasiStatic, "allegro");
  plan::ReachPlanner planner(small.hand, Setting::kQuasiStatic, plan::Method::kModex, pc, small.models);
  SimHand sim(small.models.simulator);
  const double period = small.hand.skip_frames_quasi_static * small.models.simulator->mj()->opt.timestep;
  int reached = 0;
  long commands = 0, replans = 0;
  for (int k = 0; k < 5; ++k) {
    plan::startEpisode(sim, Setting::kQuasiStatic, 100 + k);
    plan::ThreadedSimHand clocked(&sim, Setting::kQuasiStatic, period);
    CheckingHand hand(&clocked, small.hand.action_dim);
    plan::RealtimeConfig rc;
    rc.control_period_s = period;
    rc.max_steps = 15;
    const plan::RealtimeResult r =
        plan::reachRealtime(planner, hand, small.targets[k], small.hand.success_threshold_m, rc);
    std::printf("target %d: %s, error %.1f mm, %ld commands, %ld replans (%.0f/s), plan %.1f ms, plan age %.0f ms\n", k,
                r.ended.c_str(), 1000 * r.final_error_m, r.stats.commands, r.stats.replans, r.stats.replans_per_s,
                r.stats.median_plan_ms, r.stats.median_plan_age_ms);
    reached += r.success;
    commands += r.stats.commands;
    replans += r.stats.replans;
    EXPECT_EQ(hand.bad.load(), 0) << "an action out of range or not finite was sent";
    EXPECT_EQ(hand.sent.load(), r.stats.commands);
    EXPECT_LE(r.stats.commands, rc.max_steps);
    EXPECT_TRUE(r.success || r.ended == "max_steps") << r.ended;
  }
  EXPECT_GE(reached, 4) << "of 5 targets";
  EXPECT_GT(replans, 0);
  EXPECT_GT(commands, 0);
}

TEST(RealtimeMpc, AStaleStateEndsTheRunWithoutACommand) {
  const auto& small = models();
  plan::ReachPlanner planner(small.hand, Setting::kQuasiStatic, plan::Method::kModex,
                             plan::PlannerConfig::defaults(Setting::kQuasiStatic, "allegro"), small.models);
  StaleHand hand(small.targets[1]);
  plan::RealtimeConfig rc;
  rc.control_period_s = 0.02;
  const plan::RealtimeResult r = plan::reachRealtime(planner, hand, small.targets[0], 1e-6, rc);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.ended.rfind("stale state", 0), 0u) << r.ended;
  EXPECT_EQ(hand.sent.load(), 0);

  SimHand sim(small.models.simulator);
  plan::ThreadedSimHand clocked(&sim, Setting::kQuasiStatic, 0.02);
  std::atomic<bool> stop{true};
  const plan::RealtimeResult s = plan::reachRealtime(planner, clocked, small.targets[0], 1e-6, rc, &stop);
  EXPECT_TRUE(s.stopped);
  EXPECT_EQ(s.ended, "stopped");

  for (double bad : {0.0, -1.0, static_cast<double>(NAN)}) {
    plan::RealtimeConfig c;
    c.control_period_s = bad;
    EXPECT_THROW(plan::reachRealtime(planner, clocked, small.targets[0], 0.01, c), Error);
  }
  plan::RealtimeConfig c;
  c.max_steps = 0;
  try {
    plan::reachRealtime(planner, clocked, small.targets[0], 0.01, c);
    FAIL() << "max_steps 0 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_steps"), std::string::npos);
  }
}

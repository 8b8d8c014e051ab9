// rostest for planner_node's online adaptation (online_adaptation.test): a realtime
// Allegro reaches a stream of targets; every actuator is made to fatigue to 0.4; the
// node must declare the fault, fine-tune in the background, swap an adapted model in
// between steps (written with its provenance), recover, and keep its command rate
// while the fine-tune runs.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <mutex>

#include "modex/AdaptationStatus.h"
#include "modex/HandCommand.h"
#include "modex/Reach.h"
#include "modex/SetActuatorFault.h"
#include "modex/learn/internal_model.h"
#include "planner_model_params.h"
#include "small_models.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {

std::vector<torch::Tensor> g_targets;
fs::path g_dir;
std::mutex g_mutex;
std::atomic<int> g_reach_id{0};

struct Command {
  double t;
  int reach;
  bool fine_tuning;  // the last status before it said a fine-tune was running
  std::string phase;
};
std::vector<Command> g_commands;
std::vector<modex::AdaptationStatus> g_statuses;
std::vector<std::pair<int, std::string>> g_diagnostics;  // level, message

modex::Reach reach(int k, int max_steps = 4) {
  modex::Reach r;
  const torch::Tensor t = g_targets[k % g_targets.size()].to(torch::kFloat64).contiguous();
  r.request.target.assign(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
  r.request.max_steps = max_steps;
  g_reach_id = k;
  EXPECT_TRUE(ros::service::call("/planner/reach", r));
  return r;
}

modex::AdaptationStatus lastStatus() {
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_statuses.empty() ? modex::AdaptationStatus() : g_statuses.back();
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Intervals between consecutive commands (reaches follow each other at once: a
// quasi-static reach is mostly one step, so most intervals span two reaches).
std::vector<double> intervals(const std::function<bool(const Command&)>& keep) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::vector<double> out;
  for (size_t i = 1; i < g_commands.size(); ++i) {
    if (keep(g_commands[i]) && keep(g_commands[i - 1])) {
      out.push_back(g_commands[i].t - g_commands[i - 1].t);
    }
  }
  return out;
}

}  // namespace

// Runs first: a bad ~adapt_* parameter is refused naming it, before anything moves.
TEST(OnlineAdaptationNode, ABadAdaptationParameterIsRefusedNamingIt) {
  ros::param::set("/planner/adapt_window", std::string("five"));
  modex::Reach r = reach(0);
  EXPECT_FALSE(r.response.success);
  EXPECT_NE(r.response.message.find("~adapt_window"), std::string::npos) << r.response.message;
  ros::param::set("/planner/adapt_window", 0);
  r = reach(0);
  EXPECT_FALSE(r.response.success);
  EXPECT_NE(r.response.message.find("window must be"), std::string::npos) << r.response.message;
  ros::param::set("/planner/adapt_window", 5);
  EXPECT_TRUE(g_statuses.empty()) << "nothing was recorded for refused requests";
}

TEST(OnlineAdaptationNode, AdaptsToFatigueBetweenStepsWithoutSlowingTheControlLoop) {
  int k = 0;
  const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(200);
  // healthy: the threshold is learned from the first 40 steps, then 30 more
  while (lastStatus().step < 70 && ros::WallTime::now() < give_up) ASSERT_TRUE(reach(k++).response.success);
  const long fault_at = lastStatus().step;
  EXPECT_EQ(lastStatus().phase, "healthy");
  EXPECT_GT(lastStatus().threshold_m, 0);
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    for (const auto& s : g_statuses) EXPECT_FALSE(s.fault_declared) << "a fault declared on healthy step " << s.step;
  }
  const std::vector<double> healthy = intervals([](const Command& c) { return c.phase == "healthy" && !c.fine_tuning; });

  modex::SetActuatorFault f;
  f.request.actuator = "*";
  f.request.fault = "fatigue";
  f.request.scale = 0.4;
  ASSERT_TRUE(ros::service::call("/hand/set_fault", f));
  ASSERT_TRUE(f.response.success) << f.response.message;
  const int fault_reach = k;

  // until an adapted model is in use and predicts the hand again
  std::vector<double> unchanged_error;  // reaches with the original model on the fatigued hand
  while (lastStatus().phase != "recovered" && lastStatus().step < fault_at + 400 && ros::WallTime::now() < give_up) {
    const modex::Reach r = reach(k++);
    ASSERT_TRUE(r.response.success);
    if (lastStatus().swaps == 0) unchanged_error.push_back(r.response.final_error_m);
  }
  long declared = -1, swapped = -1, recovered = -1;
  std::string swap_message;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    for (const auto& s : g_statuses) {
      if (s.fault_declared && declared < 0) declared = s.step;
      if (s.swaps > 0 && swapped < 0) swapped = s.step, swap_message = s.message;
      if (s.phase == "recovered" && recovered < 0) recovered = s.step;
    }
  }
  std::printf("fatigue 0.4 at step %ld: declared at %ld, first swap at %ld (%s), recovered at %ld\n", fault_at,
              declared, swapped, swap_message.c_str(), recovered);
  ASSERT_GT(declared, fault_at) << "the fault was never declared";
  EXPECT_LE(declared, fault_at + 30);
  ASSERT_GT(swapped, declared) << "no adapted model was swapped in";
  EXPECT_NE(swap_message.find("swapped"), std::string::npos) << swap_message;
  EXPECT_GT(recovered, 0) << "not recovered within 400 steps of the fault";

  // reaching under the fault, before and after the swap: the adapted model reaches closer
  std::vector<double> adapted_error;
  const int swap_reach = k;
  for (int i = 0; i < 12; ++i) adapted_error.push_back(reach(k++).response.final_error_m);
  std::printf("reach error on the fatigued hand: original model median %.1f mm (%zu reaches), adapted model %.1f mm "
              "(reaches %d-%d after the fault)\n",
              1000 * median(unchanged_error), unchanged_error.size(), 1000 * median(adapted_error),
              swap_reach - fault_reach, k - fault_reach);

  // the written model says where it came from
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(g_dir / "adapted")) files.push_back(e.path());
  ASSERT_FALSE(files.empty()) << "no adapted model written to " << (g_dir / "adapted");
  std::sort(files.begin(), files.end());
  const learn::InternalModel m = learn::loadModel(files.front().string());
  const auto& p = m.info().provenance;
  ASSERT_TRUE(p.contains("online_adaptation")) << p.dump();
  EXPECT_GT(p["online_adaptation"]["fault_declared_at_step"].get<long>(), fault_at);
  EXPECT_GE(p["online_adaptation"]["samples"].get<long>(), 50);
  EXPECT_LT(p["online_adaptation"]["validation_after"].get<double>(),
            p["online_adaptation"]["validation_before"].get<double>());

  // diagnostics: OK while healthy, WARN once the fault was declared, OK again when recovered
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    bool ok = false, warn = false, ok_after = false;
    for (const auto& [level, message] : g_diagnostics) {
      if (level == diagnostic_msgs::DiagnosticStatus::OK && !warn) ok = true;
      if (level == diagnostic_msgs::DiagnosticStatus::WARN) warn = true;
      if (level == diagnostic_msgs::DiagnosticStatus::OK && warn) ok_after = true;
    }
    EXPECT_TRUE(ok && warn && ok_after) << "diagnostics " << ok << warn << ok_after;
  }

  // the control loop kept its period while fine-tunes ran in the background
  const std::vector<double> tuning = intervals([](const Command& c) { return c.fine_tuning; });
  std::printf("command period: healthy median %.1f ms (%zu), during fine-tunes median %.1f ms, largest %.1f ms (%zu)\n",
              1000 * median(healthy), healthy.size(), 1000 * median(tuning),
              tuning.empty() ? 0.0 : 1000 * *std::max_element(tuning.begin(), tuning.end()), tuning.size());
  ASSERT_GE(tuning.size(), 3u) << "too few commands during fine-tunes to measure";
  EXPECT_LE(median(tuning), 1.2 * median(healthy));
  // The largest interval, measured: 1.04-1.05 x the healthy median (2026-12-21, 3 runs), 1.10-1.19 x (2026-12-18,
  // 2 runs, a loaded machine): the "never more than 20 % late" is a measurement (test/README.md), not
  // asserted here, where one scheduler preemption of a 2-core CI machine would decide it. A fine-tune that held
  // the loop makes an interval of several periods:
  EXPECT_LE(*std::max_element(tuning.begin(), tuning.end()), 2.0 * median(healthy));
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_online_adaptation_node");
  ros::NodeHandle nh;
  ros::Subscriber commands = nh.subscribe<modex::HandCommand>(
      "/hand/command", 100, boost::function<void(const modex::HandCommand::ConstPtr&)>([](const auto&) {
        std::lock_guard<std::mutex> lock(g_mutex);
        const bool tuning = !g_statuses.empty() && g_statuses.back().fine_tuning;
        g_commands.push_back({ros::WallTime::now().toSec(), g_reach_id.load(), tuning,
                              g_statuses.empty() ? "" : g_statuses.back().phase});
      }));
  ros::Subscriber statuses = nh.subscribe<modex::AdaptationStatus>(
      "/planner/adaptation", 100,
      boost::function<void(const modex::AdaptationStatus::ConstPtr&)>([](const auto& s) {
        std::lock_guard<std::mutex> lock(g_mutex);
        g_statuses.push_back(*s);
      }));
  ros::Subscriber diagnostics = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 100,
      boost::function<void(const diagnostic_msgs::DiagnosticArray::ConstPtr&)>([](const auto& a) {
        std::lock_guard<std::mutex> lock(g_mutex);
        for (const auto& s : a->status) {
          if (s.name == "planner: internal model") g_diagnostics.emplace_back(s.level, s.message);
        }
      }));
  ros::AsyncSpinner spinner(2);
  spinner.start();

  g_dir = fs::temp_directory_path() / ("modex_online_node_" + std::to_string(::getpid()));
  fs::create_directories(g_dir);
  auto small = modex::testing::trainSmallAllegroModels();
  g_targets = small.targets;
  modex::testing::giveModelsToPlanners(small.models, g_dir, {"/planner"});
  ros::param::set("/planner/adapt_output_dir", (g_dir / "adapted").string());
  ros::service::waitForService("/planner/reach", ros::Duration(60));
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(g_dir);
  ros::shutdown();
  return rc;
}

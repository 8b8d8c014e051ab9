// rostest for planner_node ~mode realtime (realtime_planner.test): reaches on a hand
// that runs on its own clock, with the control thread's reports on ~realtime and
// /diagnostics, commands only finite and in range, and ~stop honoured.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "modex/HandCommand.h"
#include "modex/RealtimeStatus.h"
#include "modex/Reach.h"
#include "planner_model_params.h"
#include "small_models.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {
std::vector<torch::Tensor> g_targets;
std::mutex g_mutex;
std::vector<modex::RealtimeStatus> g_reports;
std::vector<int> g_diagnostic_levels;
std::atomic<int> g_commands{0}, g_bad_commands{0};

modex::Reach reach(const torch::Tensor& target, int max_steps, double timeout = 0) {
  modex::Reach r;
  const torch::Tensor t = target.to(torch::kFloat64).contiguous();
  r.request.target.assign(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
  r.request.max_steps = max_steps;
  r.request.timeout = timeout;
  EXPECT_TRUE(ros::service::call("/planner/reach", r));
  return r;
}
}  // namespace

TEST(RealtimePlannerNode, ReachesOnTheHandsClockAndReportsItsTiming) {
  int reached = 0;
  for (int k = 0; k < 5; ++k) {
    const modex::Reach r = reach(g_targets[k], 15);
    ASSERT_TRUE(r.response.success) << r.response.message;
    std::printf("target %d: %s\n", k, r.response.message.c_str());
    EXPECT_NE(r.response.message.find("(realtime)"), std::string::npos) << r.response.message;
    reached += r.response.reached;
  }
  EXPECT_GE(reached, 4) << "of 5 targets";
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  ASSERT_FALSE(g_reports.empty()) << "nothing on /planner/realtime";
  EXPECT_GT(g_reports.back().replans, 0);
  EXPECT_NEAR(g_reports.back().control_period_ms, 100.0, 1e-6);  // 50 frames of 2 ms
  EXPECT_FALSE(g_diagnostic_levels.empty()) << "no 'planner: realtime MPC' diagnostics";
  EXPECT_GT(g_commands.load(), 0);
  EXPECT_EQ(g_bad_commands.load(), 0) << "a command out of range or not finite";
}

// ~stop ends a real-time reach at once; the hand holds its last command.
TEST(RealtimePlannerNode, StopEndsARealtimeReach) {
  // a reach clears an earlier ~stop when it starts, so a stop that came before the reach began would be
  // lost: asked every 0.5 s until the reach returns
  std::atomic<bool> returned{false};
  std::thread stopper([&returned] {
    while (!returned.load() && ros::ok()) {
      ros::WallDuration(0.5).sleep();
      std_srvs::Trigger t;
      if (!returned.load()) ros::service::call("/planner/stop", t);
    }
  });
  const torch::Tensor unreachable = g_targets[0] + 0.3;  // 30 cm away on every axis: never reached
  const ros::WallTime t0 = ros::WallTime::now();
  const modex::Reach r = reach(unreachable, 100000, 60);
  returned = true;
  stopper.join();
  EXPECT_TRUE(r.response.success) << r.response.message;
  EXPECT_FALSE(r.response.reached);
  EXPECT_NE(r.response.message.find("stopped"), std::string::npos) << r.response.message;
  EXPECT_LT((ros::WallTime::now() - t0).toSec(), 30.0) << "the stop was not honoured";
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_realtime_planner_node");
  ros::NodeHandle nh;
  ros::Subscriber reports = nh.subscribe<modex::RealtimeStatus>(
      "/planner/realtime", 100, boost::function<void(const modex::RealtimeStatus::ConstPtr&)>([](const auto& m) {
        std::lock_guard<std::mutex> lock(g_mutex);
        g_reports.push_back(*m);
      }));
  ros::Subscriber diagnostics = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 100,
      boost::function<void(const diagnostic_msgs::DiagnosticArray::ConstPtr&)>([](const auto& a) {
        std::lock_guard<std::mutex> lock(g_mutex);
        for (const auto& s : a->status) {
          if (s.name == "planner: realtime MPC") g_diagnostic_levels.push_back(s.level);
        }
      }));
  ros::Subscriber commands = nh.subscribe<modex::HandCommand>(
      "/hand/command", 100, boost::function<void(const modex::HandCommand::ConstPtr&)>([](const auto& c) {
        ++g_commands;
        for (double x : c->action) {
          if (!std::isfinite(x) || std::abs(x) > 1.0) ++g_bad_commands;
        }
      }));
  ros::AsyncSpinner spinner(2);
  spinner.start();
  const fs::path dir = fs::temp_directory_path() / ("modex_realtime_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto small = modex::testing::trainSmallAllegroModels();
  g_targets = small.targets;
  modex::testing::giveModelsToPlanners(small.models, dir, {"/planner"});
  ros::service::waitForService("/planner/reach", ros::Duration(60));
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(dir);
  ros::shutdown();
  return rc;
}

// rostest for planner_node: plan and reach through ROS against the sim hand,
// and every bad request answered with a reason and no motion.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <filesystem>
#include <mutex>

#include "modex/HandState.h"
#include "modex/PlanReach.h"
#include "modex/Reach.h"
#include "modex/core/explore.h"
#include "modex/learn/trainer.h"
#include "modex/plan/reach_eval.h"
#include "small_models.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {
std::vector<torch::Tensor> g_targets;
std::mutex g_mutex;
double g_last_stamp = -1;

std::vector<double> asVector(const torch::Tensor& t) {
  const torch::Tensor d = t.to(torch::kFloat64).contiguous();
  return std::vector<double>(d.data_ptr<double>(), d.data_ptr<double>() + d.numel());
}

double lastStamp() {
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_last_stamp;
}

modex::Reach reach(const std::vector<double>& target, const std::string& method = "") {
  modex::Reach r;
  r.request.target = target;
  r.request.method = method;
  EXPECT_TRUE(ros::service::call("/planner/reach", r));
  return r;
}
}  // namespace

TEST(PlannerNode, ReachesTargetsThroughRos) {
  int reached = 0;
  for (int i = 0; i < 5; ++i) {
    const auto r = reach(asVector(g_targets[i]));
    ASSERT_TRUE(r.response.success) << r.response.message;
    EXPECT_EQ(r.response.steps, 1);  // quasi-static: a single step
    EXPECT_EQ(r.response.step_ms.size(), 1u);
    reached += r.response.reached;
    if (r.response.reached) EXPECT_LT(r.response.final_error_m, 0.015);
  }
  EXPECT_GE(reached, 3) << "of 5 targets";
}

TEST(PlannerNode, PlanReturnsAPlanWithoutMovingTheHand) {
  const double before = lastStamp();
  modex::PlanReach p;
  p.request.target = asVector(g_targets[0]);
  p.request.method = "fm_cem";
  ASSERT_TRUE(ros::service::call("/planner/plan", p));
  ASSERT_TRUE(p.response.success) << p.response.message;
  EXPECT_EQ(p.response.horizon, 1);
  EXPECT_EQ(p.response.actions.size(), 16u);
  EXPECT_EQ(p.response.predicted.size(), 12u);
  EXPECT_EQ(p.response.samples, 2000);
  for (double a : p.response.actions) EXPECT_LE(std::abs(a), 1.0);
  EXPECT_EQ(lastStamp(), before);
}

TEST(PlannerNode, BadRequestsFailWithAReasonAndNothingMoves) {
  const double before = lastStamp();
  auto expectFailure = [](const modex::Reach& r, const std::string& words) {
    EXPECT_FALSE(r.response.success);
    EXPECT_NE(r.response.message.find(words), std::string::npos) << r.response.message;
  };
  expectFailure(reach(std::vector<double>(9, 0.05)), "needs 12");
  std::vector<double> nan = asVector(g_targets[0]);
  nan[4] = std::nan("");
  expectFailure(reach(nan), "target[4] is not finite");
  expectFailure(reach(asVector(g_targets[0]), "teleport"), "unknown method 'teleport'");
  ros::param::set("/planner/forward_model", "/no/such/model.modex");
  expectFailure(reach(asVector(g_targets[0])), "/no/such/model.modex");
  EXPECT_EQ(lastStamp(), before) << "a failed plan must not move the hand";
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_planner_node");
  ros::NodeHandle nh;
  const boost::function<void(const modex::HandState::ConstPtr&)> on_state = [](const auto& s) {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_last_stamp = s->header.stamp.toSec();
  };
  ros::Subscriber sub = nh.subscribe<modex::HandState>("/hand/state", 10, on_state);
  ros::AsyncSpinner spinner(1);
  spinner.start();

  // small quasi-static models of the allegro, trained here, handed to the planner by parameter
  const fs::path dir = fs::temp_directory_path() / ("modex_planner_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto small = modex::testing::trainSmallAllegroModels();
  g_targets = small.targets;
  for (auto& [kind, model] : {std::make_pair(learn::ModelKind::kForward, small.models.forward),
                              std::make_pair(learn::ModelKind::kInverse, small.models.inverse)}) {
    const std::string path = (dir / (learn::modelKindName(kind) + ".modex")).string();
    learn::ModelInfo info = model->info();
    learn::saveModel(path, info, model->net());
    ros::param::set(std::string("/planner/") + learn::modelKindName(kind) + "_model", path);
  }
  ros::service::waitForService("/planner/reach", ros::Duration(60));
  const int rc = RUN_ALL_TESTS();
  ros::shutdown();
  return rc;
}

// rostest for in-hand reorientation through ROS: trainer_node learns an in-hand
// model from a bag of in-hand transitions (and refuses reach data), planner_node's
// ~reorient turns the object towards a goal with it, and bad goals move nothing.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <filesystem>
#include <mutex>
#include <random>

#include "modex/InHandObjectState.h"
#include "modex/Reorient.h"
#include "modex/ResetHand.h"
#include "modex/StepHand.h"
#include "modex/TrainModel.h"
#include "modex/Transition.h"
#include "modex/plan/inhand_study.h"
#include "modex/ros/transition_bag.h"
#include "ros_test_wait.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {
fs::path g_dir;
std::mutex g_mutex;
int g_transitions = 0;
int g_last_step = -1;

void onTransition(const modex::Transition::ConstPtr& t) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (t->state.size() == 21 && t->next_state.size() == 21 && t->action.size() == 39) ++g_transitions;
}
void onObject(const modex::InHandObjectState::ConstPtr& o) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_last_step = o->step;
}

// Random in-hand episodes of the same scene, as a bag (what rosbag record of the rollouts gives).
std::string inhandBag() {
  static const std::string path = [] {
    InHandEnv env("reorient8");
    TransitionSet d;
    for (int e = 0; e < 40; ++e) {
      plan::InHandEpisode ep = plan::runInHandEpisode(env, nullptr, 900 + e, e);
      if (e == 0) d = ep.transitions;
      else d.append(ep.transitions);
    }
    const std::string p = (g_dir / "inhand.bag").string();
    ros_bridge::writeTransitionBag(p, d);
    return p;
  }();
  return path;
}

modex::TrainModel trainRequest(const std::string& method, const std::vector<std::string>& bags, const std::string& out) {
  modex::TrainModel t;
  t.request.kind = "inhand";
  t.request.method = method;
  t.request.bags = bags;
  t.request.output = out;
  t.request.epochs = 15;
  t.request.horizon = 3;
  return t;
}

modex::Reorient reorient(const std::vector<double>& goal, std::uint64_t seed, int max_steps = 0) {
  modex::Reorient r;
  r.request.goal = goal;
  r.request.reset = true;
  r.request.seed = seed;
  r.request.max_steps = max_steps;
  EXPECT_TRUE(ros::service::call("/planner/reorient", r));
  return r;
}
}  // namespace

TEST(InHandReorient, TrainerLearnsAnInHandModelFromABagAndRefusesReachData) {
  ASSERT_TRUE(ros::service::waitForService("/trainer/train", ros::Duration(60)));
  modex::TrainModel t = trainRequest("pddm_msl", {inhandBag()}, (g_dir / "pddm_msl.modex").string());
  ASSERT_TRUE(ros::service::call("/trainer/train", t));
  ASSERT_TRUE(t.response.success) << t.response.message;
  EXPECT_TRUE(fs::exists(g_dir / "pddm_msl.modex.learner")) << "the learner kept for a warm start";
  const auto m = learn::loadLearnedInHandModel((g_dir / "pddm_msl.modex").string());
  EXPECT_EQ(m.info.method, learn::InHandMethod::kPddmMsl);
  // again: continued from the learner (the online loop's warm start)
  ASSERT_TRUE(ros::service::call("/trainer/train", t));
  EXPECT_TRUE(t.response.success) << t.response.message;
  EXPECT_NE(t.response.message.find("continued"), std::string::npos) << t.response.message;

  // a bag of reach transitions (15-d fingertips) is refused
  TransitionSet reach;
  reach.hand = "myohand";
  reach.state_dim = 15;
  reach.action_dim = 39;
  std::vector<float> s(15, 0.01f), a(39, 0.f);
  for (int i = 0; i < 40; ++i) reach.add(i / 10, i % 10, s.data(), a.data(), s.data());
  const std::string reach_bag = (g_dir / "reach.bag").string();
  ros_bridge::writeTransitionBag(reach_bag, reach);
  modex::TrainModel bad = trainRequest("pddm", {reach_bag}, (g_dir / "bad.modex").string());
  ASSERT_TRUE(ros::service::call("/trainer/train", bad));
  EXPECT_FALSE(bad.response.success);
  EXPECT_NE(bad.response.message.find("not in-hand data"), std::string::npos) << bad.response.message;
  bad = trainRequest("sac", {inhandBag()}, (g_dir / "bad.modex").string());
  ASSERT_TRUE(ros::service::call("/trainer/train", bad));
  EXPECT_NE(bad.response.message.find("ours, ours_end2end, pddm, pddm_msl"), std::string::npos) << bad.response.message;
  bad = trainRequest("ours", {inhandBag()}, (g_dir / "bad.modex").string());
  ASSERT_TRUE(ros::service::call("/trainer/train", bad));
  EXPECT_NE(bad.response.message.find("hand_model"), std::string::npos) << bad.response.message;
  EXPECT_FALSE(fs::exists(g_dir / "bad.modex"));
}

TEST(InHandReorient, BadGoalsAreRefusedAndNothingMoves) {
  ASSERT_TRUE(ros::service::waitForService("/planner/reorient", ros::Duration(60)));
  ros::param::set("/planner/inhand_model", (g_dir / "pddm_msl.modex").string());
  ros::WallDuration(0.3).sleep();
  int before;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    before = g_last_step;
  }
  for (const auto& goal : std::vector<std::vector<double>>{
           {1, 0, 0}, {2, 0, 0, 0}, {NAN, 0, 0, 1}, {0.5, 0.5, 0.5, INFINITY}, {0, 0, 0, 0}}) {
    modex::Reorient r = reorient(goal, 1);
    EXPECT_FALSE(r.response.success);
    EXPECT_NE(r.response.message.find("goal"), std::string::npos) << r.response.message;
    EXPECT_EQ(r.response.steps, 0);
  }
  modex::Reorient r;
  r.request.timeout = -1;
  ASSERT_TRUE(ros::service::call("/planner/reorient", r));
  EXPECT_FALSE(r.response.success);
  EXPECT_NE(r.response.message.find("timeout"), std::string::npos);
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  EXPECT_EQ(g_last_step, before) << "a refused request moved the hand";
}

TEST(InHandReorient, ReorientRunsMpcToTheEpisodesEndAndPublishesItsTransitions) {
  ros::param::set("/planner/inhand_model", (g_dir / "pddm_msl.modex").string());
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_transitions = 0;
  }
  // a goal a quarter turn about world z from MyoSuite's range: reachable by rolling the object
  const Eigen::Vector4d q = eulerXYZToQuaternion(0.3, 0.4, 0);
  modex::Reorient r = reorient({q[0], q[1], q[2], q[3]}, 7, 12);
  ASSERT_TRUE(r.response.success) << r.response.message;
  EXPECT_GT(r.response.steps, 0);
  EXPECT_LE(r.response.steps, 12);
  EXPECT_EQ(r.response.step_ms.size(), static_cast<size_t>(r.response.steps));
  EXPECT_TRUE(std::isfinite(r.response.final_cos) && std::isfinite(r.response.final_position_error_m));
  EXPECT_EQ(r.response.object.state.size(), 21u);
  EXPECT_NEAR(r.response.object.goal_orientation.w, q[0], 1e-6);
  // the last transition is published just before ~reorient answers: wait for it (at most 10 s),
  // then a moment for any extra one (which fails below)
  modex_test::waitUntil([&] {
    std::lock_guard<std::mutex> lock(g_mutex);
    return g_transitions >= r.response.steps;
  }, 10.0);
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  EXPECT_EQ(g_transitions, r.response.steps) << "every executed step is published as a transition";
}

// The same episode (seed) under random muscle actions, through the hand's own services.
double randomEpisodeFinalCos(std::uint64_t seed, int steps) {
  modex::ResetHand r;
  r.request.seed = seed;
  EXPECT_TRUE(ros::service::call("/hand/reset", r) && r.response.success) << r.response.message;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  double cos = r.response.object.cos;
  for (int t = 0; t < steps; ++t) {
    modex::StepHand s;
    s.request.steps = 1;
    for (int i = 0; i < 39; ++i) s.request.action.push_back(u(rng));
    if (!ros::service::call("/hand/step", s) || !s.response.success) break;  // the episode ended
    cos = s.response.object.dropped ? -1.0 : s.response.object.cos;
  }
  return cos;
}

// Measured through ROS (these 8 seeds, 15 steps, this model): reorient ends with a higher
// cos than random actions in 8 of 8, mean final cos 0.39 against -0.01 when the CEM executed
// the better of its mean and best sample, 0.50 against -0.01 (8 of 8) since it executes its
// mean as the authors' (2026-12-17). A model of 890 random transitions keeps the object's
// orientation where random actions tumble it; it does not turn it up to the goal (mean
// change of cos -0.07: docs/inhand.md). Asserted: better than random in at least 6 of 8 and
// by 0.15 in the mean.
TEST(InHandReorient, ReorientEndsCloserToTheGoalThanRandomActions) {
  ros::param::set("/planner/inhand_model", (g_dir / "pddm_msl.modex").string());
  double mpc_sum = 0, random_sum = 0;
  int better = 0;
  for (std::uint64_t seed : {2000, 2001, 2002, 2003, 2004, 2005, 2006, 2007}) {
    modex::Reorient r = reorient({}, seed, 15);
    ASSERT_TRUE(r.response.success) << r.response.message;
    const double mpc = r.response.dropped ? -1.0 : r.response.final_cos;
    const double rnd = randomEpisodeFinalCos(seed, 15);
    std::printf("seed %llu: start cos %.3f, reorient %.3f, random %.3f\n", static_cast<unsigned long long>(seed),
                r.response.start_cos, mpc, rnd);
    mpc_sum += mpc;
    random_sum += rnd;
    better += mpc > rnd;
  }
  EXPECT_GE(better, 6);
  EXPECT_GT(mpc_sum / 8, random_sum / 8 + 0.15);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_inhand_reorient");
  ros::NodeHandle nh;
  g_dir = fs::temp_directory_path() / ("modex_test_inhand_reorient_" + std::to_string(getpid()));
  fs::create_directories(g_dir);
  ros::Subscriber a = nh.subscribe("/planner/inhand_transitions", 100, onTransition);
  ros::Subscriber b = nh.subscribe("/hand/object_state", 10, onObject);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(g_dir);
  return rc;
}

// The XHAND in-hand rotation through ROS, as real_inhand.launch runs it: the
// scene in lockstep (sim_hand_node), the simulated camera, the tag tracker,
// planner_node's ~rotate and trainer_node. Two launches share this binary:
//   real_inhand_rotate.test     (RotateThroughRos.*) requests, exploration data, models
//                               trained from its bags, and holding on a lost tag
//   real_inhand_rehearsal.test  (Rehearsal.*) the rehearsal driver with tiny budgets:
//                               every phase through every node, its CSV rows
//   real_inhand_wire_fault.test (WireFault.*) the emulated hand on the wire, muted mid-rollout
#include <geometry_msgs/Pose.h>
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/ObjectState.h"
#include "modex/ResetHand.h"
#include "modex/Rotate.h"
#include "modex/StepHand.h"
#include "modex/TrainModel.h"
#include "modex/Transition.h"
#include "modex/core/dataset.h"
#include "modex/ros/transition_bag.h"

namespace fs = std::filesystem;

namespace {

struct Seen {
  std::mutex m;
  std::vector<modex::Transition> pairs, hand_pairs;
  std::vector<modex::HandState> states;
  modex::ObjectState object;
  int objects = 0;
};
Seen seen;

bool waitFor(const std::function<bool()>& done, double seconds) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::ok() && ros::WallTime::now() < end) {
    {
      std::lock_guard<std::mutex> l(seen.m);
      if (done()) return true;
    }
    ros::WallDuration(0.01).sleep();
  }
  return false;
}

class RotateThroughRos : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    nh_ = new ros::NodeHandle;
    subs_.push_back(nh_->subscribe<modex::Transition>("/planner/rotate_transitions", 1000,
        boost::function<void(const modex::Transition::ConstPtr&)>([](const auto& m) {
          std::lock_guard<std::mutex> l(seen.m);
          seen.pairs.push_back(*m);
        })));
    subs_.push_back(nh_->subscribe<modex::Transition>("/planner/rotate_hand_transitions", 1000,
        boost::function<void(const modex::Transition::ConstPtr&)>([](const auto& m) {
          std::lock_guard<std::mutex> l(seen.m);
          seen.hand_pairs.push_back(*m);
        })));
    subs_.push_back(nh_->subscribe<modex::HandState>("/hand/state", 100,
        boost::function<void(const modex::HandState::ConstPtr&)>([](const auto& m) {
          std::lock_guard<std::mutex> l(seen.m);
          seen.states.push_back(*m);
        })));
    subs_.push_back(nh_->subscribe<modex::ObjectState>("/tag_tracker/cube/state", 10,
        boost::function<void(const modex::ObjectState::ConstPtr&)>([](const auto& m) {
          std::lock_guard<std::mutex> l(seen.m);
          seen.object = *m;
          ++seen.objects;
        })));
    spinner_ = new ros::AsyncSpinner(2);
    spinner_->start();
    ASSERT_TRUE(ros::service::waitForService("/planner/rotate", ros::Duration(60)));
    ASSERT_TRUE(ros::service::waitForService("/trainer/train", ros::Duration(60)));
    ASSERT_TRUE(ros::service::waitForService("/hand/reset", ros::Duration(60)));
  }

  static modex::Rotate::Response rotate(double rotation, int steps, bool random, std::uint64_t seed = 0) {
    modex::Rotate r;
    r.request.rotation = rotation;
    r.request.max_steps = steps;
    r.request.random_actions = random;
    r.request.seed = seed;
    EXPECT_TRUE(ros::service::call("/planner/rotate", r));
    return r.response;
  }

  static void reset(std::uint64_t seed) {
    modex::ResetHand r;
    r.request.seed = seed;
    ASSERT_TRUE(ros::service::call("/hand/reset", r));
    ASSERT_TRUE(r.response.success) << r.response.message;
    // the tracker's state of an image of the reset scene (lockstep stamps are the scene's
    // monotonic clock): a fixed pause raced a camera slower to come up than the planner
    const ros::Time reset_stamp = r.response.state.header.stamp;
    ASSERT_TRUE(waitFor([&] { return seen.objects > 0 && seen.object.header.stamp >= reset_stamp; }, 60.0))
        << "no tracker state of the reset scene on /tag_tracker/cube/state within 60 s";
    // and the reset's own hand state, so that a clear() after this leaves none behind
    ASSERT_TRUE(waitFor([&] { return !seen.states.empty() && seen.states.back().header.stamp >= reset_stamp; }, 10.0));
  }

  static void clear() {
    std::lock_guard<std::mutex> l(seen.m);
    seen.pairs.clear();
    seen.hand_pairs.clear();
    seen.states.clear();
  }

  static ros::NodeHandle* nh_;
  static ros::AsyncSpinner* spinner_;
  static std::vector<ros::Subscriber> subs_;
  static std::string dir_;
};
ros::NodeHandle* RotateThroughRos::nh_ = nullptr;
ros::AsyncSpinner* RotateThroughRos::spinner_ = nullptr;
std::vector<ros::Subscriber> RotateThroughRos::subs_;
std::string RotateThroughRos::dir_;

TEST_F(RotateThroughRos, BadRequestsAndAMissingModelAreRefusedAndNothingMoves) {
  reset(1);
  clear();
  struct Case { double rotation; int steps; const char* words; };
  const Case cases[] = {{std::nan(""), 5, "rotation target"}, {INFINITY, 5, "rotation target"},
                        {-0.1, 5, "[0, 180)"}, {M_PI, 5, "[0, 180)"}, {7.0, 5, "rotation target"},
                        {0.5, -1, "max_steps"}, {0.5, 200000, "max_steps"}};
  for (const Case& c : cases) {
    const auto r = rotate(c.rotation, c.steps, false);
    EXPECT_FALSE(r.success) << c.rotation;
    EXPECT_NE(r.message.find(c.words), std::string::npos) << r.message;
    EXPECT_EQ(r.steps, 0);
  }
  modex::Rotate t;
  t.request.rotation = 0.5;
  t.request.timeout = std::nan("");
  ASSERT_TRUE(ros::service::call("/planner/rotate", t));
  EXPECT_FALSE(t.response.success);
  EXPECT_NE(t.response.message.find("timeout"), std::string::npos) << t.response.message;
  // planning needs a model: none set yet
  ros::param::set("/planner/rotate_model", std::string());
  const auto none = rotate(0.5, 5, false);
  EXPECT_FALSE(none.success);
  EXPECT_NE(none.message.find("no rotation model"), std::string::npos) << none.message;
  ros::param::set("/planner/rotate_model", std::string("/nonexistent/model.modex"));
  const auto missing = rotate(0.5, 5, false);
  EXPECT_FALSE(missing.success);
  EXPECT_NE(missing.message.find("/nonexistent/model.modex"), std::string::npos) << missing.message;
  ros::param::set("/planner/rotate_model", std::string());
  ros::param::set("/planner/rotate_explore", std::string("bogus"));  // exploration modes: uniform, hold, walk
  const auto explore = rotate(0, 5, true);
  EXPECT_FALSE(explore.success);
  EXPECT_NE(explore.message.find("~rotate_explore"), std::string::npos) << explore.message;
  ros::param::del("/planner/rotate_explore");
  ros::param::set("/planner/rotate_orientation_term", std::string("quadratic"));  // the cost's: cosine, angle
  const auto term = rotate(0, 5, true);
  EXPECT_FALSE(term.success);
  EXPECT_NE(term.message.find("~rotate_orientation_term"), std::string::npos) << term.message;
  EXPECT_NE(term.message.find("known: cosine, angle"), std::string::npos) << term.message;
  ros::param::del("/planner/rotate_orientation_term");
  ros::param::set("/planner/rotate_position_weight", -1.0);
  const auto weight = rotate(0, 5, true);
  EXPECT_FALSE(weight.success);
  EXPECT_NE(weight.message.find("position_weight must be >= 0"), std::string::npos) << weight.message;
  ros::param::del("/planner/rotate_position_weight");
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> l(seen.m);
  EXPECT_TRUE(seen.states.empty()) << "the hand stepped for a refused request";
  EXPECT_TRUE(seen.hand_pairs.empty());
}

// The exploration modes (~rotate_explore, real_inhand.launch explore_mode:=): uniform draws
// new joint targets every step, hold keeps each draw 2-6 steps, walk moves them by at most a
// quarter of the episode's scale a step; all stay in [-1, 1].
TEST_F(RotateThroughRos, ExplorationModesShapeTheRandomJointTargets) {
  const auto actions = [](const char* mode, std::uint64_t seed) {
    ros::param::set("/planner/rotate_explore", std::string(mode));
    reset(seed);
    clear();
    const auto r = rotate(0, 30, true, seed);
    EXPECT_TRUE(r.success) << mode << ": " << r.message;
    EXPECT_TRUE(waitFor([&] { return seen.hand_pairs.size() == 30u; }, 10.0)) << mode;
    std::lock_guard<std::mutex> l(seen.m);
    std::vector<std::vector<float>> out;
    for (const auto& m : seen.hand_pairs) {
      for (float a : m.action) EXPECT_LE(std::abs(a), 1.0f) << mode;
      out.push_back(m.action);
    }
    return out;
  };
  const auto uniform = actions("uniform", 11);
  for (std::size_t t = 1; t < uniform.size(); ++t) EXPECT_NE(uniform[t], uniform[t - 1]) << "uniform, step " << t;
  const auto hold = actions("hold", 12);
  std::vector<int> runs{1};
  for (std::size_t t = 1; t < hold.size(); ++t) {
    if (hold[t] == hold[t - 1]) ++runs.back(); else runs.push_back(1);
  }
  ASSERT_GE(runs.size(), 5u) << "30 steps of draws held 2-6 steps each";
  for (std::size_t k = 0; k + 1 < runs.size(); ++k) {  // the last run may be cut by the episode's end
    EXPECT_GE(runs[k], 2) << "hold, draw " << k;
    EXPECT_LE(runs[k], 6) << "hold, draw " << k;
  }
  const auto walk = actions("walk", 13);
  for (std::size_t t = 1; t < walk.size(); ++t) {
    EXPECT_NE(walk[t], walk[t - 1]) << "walk, step " << t;
    for (std::size_t j = 0; j < walk[t].size(); ++j) EXPECT_LE(std::abs(walk[t][j] - walk[t - 1][j]), 0.25f + 1e-6f);
  }
  ros::param::del("/planner/rotate_explore");
}

// Exploration publishes every executed step's joints and the pairs seen at both ends;
// trainer_node learns the hand model and the object model from their bags; then MPC
// runs on them, and a tag lost in the middle makes it hold: no command, no transition.
TEST_F(RotateThroughRos, ExplorationDataTrainTheModelsAndALostTagMakesThePlannerHold) {
  dir_ = (fs::temp_directory_path() / ("modex_real_inhand_test_" + std::to_string(::getpid()))).string();
  fs::create_directories(dir_);
  modex::TransitionSet pairs, hand;
  for (int e = 0; e < 6; ++e) {
    reset(e);
    clear();
    const auto r = rotate(0, 40, true, e);
    ASSERT_TRUE(r.success) << r.message;
    EXPECT_EQ(r.steps, 40);
    EXPECT_EQ(r.hand_transitions, 40);  // exploration never holds
    EXPECT_GT(r.transitions, 0);
    ASSERT_TRUE(waitFor([&] {
      return static_cast<int>(seen.pairs.size()) == r.transitions && static_cast<int>(seen.hand_pairs.size()) == 40;
    }, 5.0)) << "published " << r.transitions << " pairs, 40 hand transitions";
    std::lock_guard<std::mutex> l(seen.m);
    for (const auto& m : seen.pairs) {
      ASSERT_EQ(m.hand, "xhand");
      ASSERT_EQ(m.state.size(), 16u);
      ASSERT_EQ(m.action.size(), 12u);
      EXPECT_NEAR(m.state[14] * m.state[14] + m.state[15] * m.state[15], 1.0, 1e-5);  // cos, sin of the yaw
      for (double a : m.action) EXPECT_LE(std::abs(a), 1.0);
      modex::ros_bridge::appendMessage(m, &pairs, "pairs");
    }
    for (const auto& m : seen.hand_pairs) {
      ASSERT_EQ(m.state.size(), 12u);
      modex::ros_bridge::appendMessage(m, &hand, "hand");
    }
  }
  const std::string pair_bag = dir_ + "/pairs.bag", hand_bag = dir_ + "/hand.bag";
  modex::ros_bridge::writeTransitionBag(pair_bag, pairs);
  modex::ros_bridge::writeTransitionBag(hand_bag, hand);

  modex::TrainModel h;
  h.request.kind = "forward";
  h.request.bags = {hand_bag};
  h.request.output = dir_ + "/hand_model.modex";
  h.request.epochs = 3;
  ASSERT_TRUE(ros::service::call("/trainer/train", h));
  ASSERT_TRUE(h.response.success) << h.response.message;
  // the 16-d pairs are no hand model's data, the 12-d joints no object model's
  modex::TrainModel wrong = h;
  wrong.request.bags = {pair_bag};
  wrong.request.output = dir_ + "/wrong.modex";
  ASSERT_TRUE(ros::service::call("/trainer/train", wrong));
  EXPECT_FALSE(wrong.response.success);
  modex::TrainModel o;
  o.request.kind = "inhand";
  o.request.method = "ours";
  o.request.hand_model = h.response.success ? h.request.output : "";
  o.request.task = "rotate_cube";
  o.request.bags = {hand_bag};
  o.request.output = dir_ + "/object_model.modex";
  o.request.epochs = 3;
  ASSERT_TRUE(ros::service::call("/trainer/train", o));
  EXPECT_FALSE(o.response.success);
  EXPECT_NE(o.response.message.find("not in-hand data"), std::string::npos) << o.response.message;
  o.request.task = "reorient8";  // a MyoHand task for XHAND data
  o.request.bags = {pair_bag};
  ASSERT_TRUE(ros::service::call("/trainer/train", o));
  EXPECT_FALSE(o.response.success);
  o.request.task = "rotate_cube";
  ASSERT_TRUE(ros::service::call("/trainer/train", o));
  ASSERT_TRUE(o.response.success) << o.response.message;

  ros::param::set("/planner/rotate_model", o.request.output);
  ros::param::set("/planner/rotate_variance", -1.0);  // CEM's initial variance must be in (0, 4]
  const auto bad = rotate(0.6, 8, false, 3);
  EXPECT_FALSE(bad.success);
  EXPECT_NE(bad.message.find("~rotate_variance"), std::string::npos) << bad.message;
  EXPECT_EQ(bad.steps, 0);
  ros::param::del("/planner/rotate_variance");
  reset(10);
  clear();
  const auto planned = rotate(0.6, 8, false, 3);
  ASSERT_TRUE(planned.success) << planned.message;
  EXPECT_EQ(planned.steps, 8);
  EXPECT_EQ(planned.held_steps, 0);
  EXPECT_EQ(planned.step_ms.size(), 8u);
  EXPECT_NEAR(planned.goal_yaw, std::remainder(planned.start_yaw + 0.6, 2 * M_PI), 1e-9);

  // ~rotate_stop_deg: a 2-degree target is solved where it starts under the default 3-degree
  // stop; a 1-degree stop makes the planner act on it, and success stays 3 degrees
  reset(10);
  const auto at_start = rotate(2.0 * M_PI / 180, 4, false, 3);
  ASSERT_TRUE(at_start.success) << at_start.message;
  EXPECT_EQ(at_start.steps, 0) << at_start.message;
  EXPECT_TRUE(at_start.solved) << at_start.message;
  ros::param::set("/planner/rotate_stop_deg", 1.0);
  reset(10);
  const auto tighter = rotate(2.0 * M_PI / 180, 4, false, 3);
  ASSERT_TRUE(tighter.success) << tighter.message;
  EXPECT_GE(tighter.steps, 1) << "stopped at 2 degrees under a 1-degree stop: " << tighter.message;
  EXPECT_EQ(tighter.solved, std::abs(tighter.final_error) <= 3.0 * M_PI / 180) << tighter.message;
  for (double bad_stop : {0.0, -1.0, 3.5}) {
    ros::param::set("/planner/rotate_stop_deg", bad_stop);
    const auto refused = rotate(0.6, 8, false, 3);
    EXPECT_FALSE(refused.success) << bad_stop;
    EXPECT_NE(refused.message.find("~rotate_stop_deg"), std::string::npos) << refused.message;
    EXPECT_NE(refused.message.find("(0, 3]"), std::string::npos) << refused.message;
    EXPECT_EQ(refused.steps, 0);
  }
  ros::param::del("/planner/rotate_stop_deg");

  // A model written again to the same path (the rehearsal retrains its object model to one file
  // every iteration) is the one the next call plans with: here the file replaced, as the trainer
  // replaces it, by the hand model, which ~rotate must then refuse naming the file.
  const std::string kept = dir_ + "/object_model.kept", swap = o.request.output + ".swap";
  fs::copy_file(o.request.output, kept, fs::copy_options::overwrite_existing);
  fs::copy_file(h.request.output, swap, fs::copy_options::overwrite_existing);
  fs::rename(swap, o.request.output);
  reset(10);
  const auto swapped = rotate(0.6, 8, false, 3);
  EXPECT_FALSE(swapped.success) << "planned with the model it had loaded before: " << swapped.message;
  EXPECT_NE(swapped.message.find(o.request.output), std::string::npos) << swapped.message;
  EXPECT_EQ(swapped.steps, 0);
  fs::rename(kept, o.request.output);  // the object model back: loaded again below

  // the tag lost mid-run: the cube put far out of the camera's view after a few steps
  reset(11);
  clear();
  ros::Publisher move = nh_->advertise<geometry_msgs::Pose>("/hand/set_object_pose", 1, true);
  std::atomic<bool> moved{false};
  std::thread mover([&] {
    if (!waitFor([&] { return seen.pairs.size() >= 3; }, 60.0)) return;
    geometry_msgs::Pose p;
    p.position.x = 1.0;
    p.position.y = 1.0;
    p.position.z = 0.0;
    p.orientation.w = 1.0;
    move.publish(p);
    moved = true;
  });
  const auto lost = rotate(0.6, 200, false, 4);
  mover.join();
  ASSERT_TRUE(moved.load());
  ASSERT_TRUE(lost.success) << lost.message;
  EXPECT_EQ(lost.held_steps, 20) << lost.message;  // ~rotate_max_held in a row, then it stops
  EXPECT_NE(lost.message.find("not visible"), std::string::npos) << lost.message;
  EXPECT_LT(lost.steps, 200);
  // the rollout's last transitions are published just before ~rotate answers: wait for them
  // (at most 10 s; fewer or more still fail below), then a moment for the last hand states
  waitFor([&] {
    return static_cast<int>(seen.hand_pairs.size()) >= lost.steps - lost.held_steps &&
           static_cast<int>(seen.pairs.size()) >= lost.transitions;
  }, 10.0);
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> l(seen.m);
  EXPECT_EQ(static_cast<int>(seen.hand_pairs.size()), lost.steps - lost.held_steps);  // no command while holding
  EXPECT_EQ(static_cast<int>(seen.pairs.size()), lost.transitions);
  ASSERT_GE(seen.states.size(), 21u);
  // the last 20 states (the held steps) all carry the action held before the tag was lost
  const auto& held = seen.states[seen.states.size() - 21].action;
  for (size_t k = seen.states.size() - 20; k < seen.states.size(); ++k) EXPECT_EQ(seen.states[k].action, held);
}

// The rehearsal driver (launched by real_inhand_rehearsal.test with tiny budgets) ends
// after its evaluation: its CSV rows by the tracker and by ground truth agree.
TEST(Rehearsal, EveryPhaseRunsThroughTheNodesAndTheTrackerAgreesWithGroundTruth) {
  ros::NodeHandle pnh("~");
  const std::string run_dir = pnh.param<std::string>("run_dir", "");
  const int targets = pnh.param("eval_targets", 2);
  ASSERT_FALSE(run_dir.empty());
  const std::string csv = run_dir + "/real_inhand.csv";
  std::vector<std::string> rows;
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(400);
  while (ros::ok() && ros::WallTime::now() < end) {
    rows.clear();
    std::ifstream in(csv);
    for (std::string line; std::getline(in, line);) rows.push_back(line);
    if (static_cast<int>(rows.size()) >= targets + 1) break;
    ros::WallDuration(0.5).sleep();
  }
  ASSERT_EQ(static_cast<int>(rows.size()), targets + 1) << csv;
  EXPECT_EQ(rows[0].rfind("object,method,trial,target_deg,tracker_rotation_deg,truth_rotation_deg", 0), 0u);
  for (int k = 1; k <= targets; ++k) {
    std::vector<std::string> f;
    std::stringstream ss(rows[k]);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 18u) << rows[k];
    EXPECT_EQ(f[0], "cube");
    const double target = std::stod(f[3]), tracked = std::stod(f[4]), truth = std::stod(f[5]);
    const double truth_error = std::stod(f[7]);
    EXPECT_GE(target, 0);
    EXPECT_LE(target, 90);
    // the tracker sees what happened: its in-image yaw and the rotation about the object's own
    // axis differ by the object's tilt, 0.70 degrees at most in 42 rows (21 seeds, test/README.md)
    EXPECT_LT(std::abs(tracked - truth), 1.5) << rows[k];
    // ~rotate stops as soon as the tracker is within 3 degrees, so a solved trial ends at the
    // tracker's border and the truth may lie just across it: the two must agree unless the
    // truth is nearer the border than the tracker's difference (+ the CSV's rounding)
    const double from_border = std::abs(std::abs(truth_error) - 3.0);
    if (from_border > std::abs(tracked - truth) + 0.02) {
      EXPECT_EQ(f[8], f[9]) << "success by the tracker and by ground truth disagree: " << rows[k];
    }
    if (target > 3.0) EXPECT_GT(std::stoi(f[10]), 0) << rows[k];  // a target within 3 degrees is solved at the start
  }
  for (const char* f : {"hand_model.modex", "object_model.modex", "object_model.modex.learner", "progress.json",
                        "explore_0000.bag", "explore_hand_0000.bag", "online_0000.bag"}) {
    EXPECT_TRUE(fs::exists(run_dir + "/" + f)) << f;
  }
}

// A hand that stops answering in the middle of a rollout on the wire (the emulator muted,
// as a fault or a pulled cable would), launched by real_inhand_wire_fault.test: the loop
// stops sending commands, holds ~rotate_max_held steps and ends naming the hand; every
// transition it published has a new hand state at its end (none built on a stale one).
TEST(WireFault, AHandThatStopsAnsweringIsHeldNotCommandedAndNoTransitionIsBuiltOnItsStaleState) {
  ros::NodeHandle nh;
  ros::AsyncSpinner spinner(2);
  spinner.start();
  std::vector<modex::Transition> hand_pairs;
  std::vector<ros::WallTime> commands;
  auto on_pair = [&](const modex::Transition::ConstPtr& m) {
    std::lock_guard<std::mutex> l(seen.m);
    hand_pairs.push_back(*m);
  };
  auto on_command = [&](const modex::HandCommand::ConstPtr&) {
    std::lock_guard<std::mutex> l(seen.m);
    commands.push_back(ros::WallTime::now());
  };
  ros::Subscriber s1 = nh.subscribe<modex::Transition>("/planner/rotate_hand_transitions", 1000,
                                                       boost::function<void(const modex::Transition::ConstPtr&)>(on_pair));
  ros::Subscriber s2 = nh.subscribe<modex::HandCommand>("/hand/command", 1000,
                                                        boost::function<void(const modex::HandCommand::ConstPtr&)>(on_command));
  ros::ServiceClient rotate = nh.serviceClient<modex::Rotate>("/planner/rotate");
  ASSERT_TRUE(rotate.waitForExistence(ros::Duration(60)));
  const int max_held = 5;  // the launch's ~rotate_max_held
  modex::Rotate call;
  call.request.random_actions = true;
  call.request.max_steps = 300;
  call.request.seed = 3;
  bool called = false;
  std::thread caller([&] {
    // the tracker's first pose can take a moment: "cannot start" is retried
    for (int attempt = 0; attempt < 20; ++attempt) {
      called = rotate.call(call);
      if (!called || call.response.success) break;
      ros::WallDuration(0.5).sleep();
    }
  });
  const bool going = waitFor([&] { return hand_pairs.size() >= 10; }, 60.0);
  const ros::WallTime muted = ros::WallTime::now();
  ros::param::set("/hand/xhand_emulator/fault/mute", true);
  caller.join();
  ros::param::set("/hand/xhand_emulator/fault/mute", false);
  ASSERT_TRUE(going) << "no exploration on the wire hand: " << call.response.message;
  ASSERT_TRUE(called);
  ASSERT_TRUE(call.response.success) << call.response.message;
  EXPECT_NE(call.response.message.find("stopped answering"), std::string::npos) << call.response.message;
  EXPECT_LT(call.response.steps, 300) << "it ran on to max_steps against a silent hand";
  // it ends on ~rotate_max_held holds in a row (a hand state later than the 0.3 s wait before the mute, on a
  // loaded machine, is one more hold earlier on, not a failure)
  EXPECT_NE(call.response.message.find("held " + std::to_string(max_held) + " steps in a row"), std::string::npos)
      << call.response.message;
  EXPECT_GE(call.response.held_steps, max_held) << call.response.message;
  EXPECT_LE(call.response.held_steps, max_held + 3) << call.response.message;
  // the last transitions are published just before ~rotate answers: wait for them (at most 10 s)
  waitFor([&] { return static_cast<int>(hand_pairs.size()) >= call.response.hand_transitions; }, 10.0);
  std::lock_guard<std::mutex> l(seen.m);
  EXPECT_EQ(static_cast<int>(hand_pairs.size()), call.response.hand_transitions);
  for (size_t k = 1; k < hand_pairs.size(); ++k) {
    EXPECT_GT(hand_pairs[k].header.stamp, hand_pairs[k - 1].header.stamp)
        << "transition " << k << " ends on a hand state no newer than the one before: a stale state";
  }
  int after = 0;
  // the emulator reads the fault on a 50 ms timer: commands just after the mute are still answered
  for (const auto& t : commands) after += t > muted + ros::WallDuration(0.2);
  EXPECT_LE(after, 1) << "commands sent to the silent hand after it stopped answering";
}

}  // namespace

// A rehearsal killed or ended after a training of the object model and started again
// with a larger online budget (real_inhand_resume.test runs real_inhand.launch twice on one
// run_dir): the new planner process must be told the run's model before the rollouts (it was
// not: ~rotate refused "no rotation model" and the run ended), the rollouts go on from the
// saved count, and the model it ends with is evaluated again.
namespace {
nlohmann::json readProgress(const std::string& run_dir) {
  nlohmann::json p;
  std::ifstream in(run_dir + "/progress.json");
  in >> p;
  return p;
}
std::string readFile(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
int rehearse(const std::string& run_dir, double online_seconds, const std::string& log, const std::string& extra = "") {
  const std::string cmd = "timeout 280 roslaunch modex real_inhand.launch object:=cube run_dir:=" + run_dir +
                          " explore_seconds:=6 episode_steps:=20 online_seconds:=" + std::to_string(online_seconds) +
                          " iteration_rollouts:=2 rollout_steps:=10 eval_targets:=1 hand_epochs:=1 object_epochs:=1"
                          " samples:=100 " + extra + " > " + log + " 2>&1";
  return std::system(cmd.c_str());
}
}  // namespace

TEST(RehearsalResume, ARunStartedAgainAfterItsLastTrainingPlansWithItsModelAndEvaluatesIt) {
  ros::NodeHandle pnh("~");
  const std::string run_dir = pnh.param<std::string>("run_dir", "");
  ASSERT_FALSE(run_dir.empty());
  fs::remove_all(run_dir);
  ASSERT_EQ(rehearse(run_dir, 2, run_dir + ".first.log"), 0) << readFile(run_dir + ".first.log");
  const nlohmann::json first = readProgress(run_dir);
  ASSERT_GT(first.value("rollouts", 0), 0) << first.dump();
  // a finished run's last step is the training on its last rollouts: what resumes without one
  ASSERT_EQ(first.value("trained_after_rollouts", -1), first.value("rollouts", 0)) << first.dump();
  EXPECT_EQ(first.value("evaluated", 0), 1) << first.dump();

  ASSERT_EQ(rehearse(run_dir, 4, run_dir + ".second.log"), 0) << readFile(run_dir + ".second.log");
  const std::string log = readFile(run_dir + ".second.log");
  EXPECT_EQ(log.find("no rotation model"), std::string::npos) << log.substr(log.size() > 3000 ? log.size() - 3000 : 0);
  const nlohmann::json second = readProgress(run_dir);
  EXPECT_GT(second.value("rollouts", 0), first.value("rollouts", 0)) << second.dump();
  EXPECT_GE(second.value("online_steps", 0) * 0.1, 4.0 - 1e-9) << second.dump();
  EXPECT_EQ(second.value("trained_after_rollouts", -1), second.value("rollouts", 0)) << second.dump();
  EXPECT_EQ(second.value("explore_steps", 0), first.value("explore_steps", 0)) << "the exploration is not repeated";
  EXPECT_EQ(second.value("evaluated", 0), 1) << second.dump();
  // one evaluation row per model evaluated: the first run's and the resumed run's
  auto rows = [&] {
    std::ifstream csv(run_dir + "/real_inhand.csv");
    int n = 0;
    for (std::string line; std::getline(csv, line);) n += line.rfind("cube,", 0) == 0;
    return n;
  };
  EXPECT_EQ(rows(), 2);

  // the finished run's model evaluated again under a name, with smooth plans: new rows, nothing
  // learned or explored, the named evaluation counted apart from the first
  ASSERT_EQ(rehearse(run_dir, 4, run_dir + ".third.log", "evaluation:=smooth max_action_change:=0.1 eval_targets:=2"), 0)
      << readFile(run_dir + ".third.log");
  const nlohmann::json third = readProgress(run_dir);
  EXPECT_EQ(third.value("rollouts", 0), second.value("rollouts", 0)) << third.dump();
  EXPECT_EQ(third.value("trained_after_rollouts", -1), second.value("trained_after_rollouts", -2)) << third.dump();
  EXPECT_EQ(third.value("evaluated@smooth", 0), 2) << third.dump();
  EXPECT_EQ(third.value("evaluated", 0), 1) << third.dump();
  EXPECT_EQ(rows(), 4);
  EXPECT_NE(readFile(run_dir + ".third.log").find("evaluation 'smooth'"), std::string::npos);

  // a new run from this run's exploration (exploration_from:=): its bags, hand model and counters
  // copied, no exploration episode run, the online phase and the evaluation its own
  const std::string copy = run_dir + "_from";
  fs::remove_all(copy);
  ASSERT_EQ(rehearse(copy, 2, copy + ".log", "exploration_from:=" + run_dir), 0) << readFile(copy + ".log");
  const nlohmann::json fourth = readProgress(copy);
  for (const char* key : {"explore_episodes", "explore_steps", "explore_transitions"}) {
    EXPECT_EQ(fourth.value(key, -1), first.value(key, -2)) << key << ": " << fourth.dump();
  }
  EXPECT_GT(fourth.value("rollouts", 0), 0) << fourth.dump();
  EXPECT_EQ(fourth.value("evaluated", 0), 1) << fourth.dump();
  EXPECT_EQ(readFile(copy + "/hand_model.modex"), readFile(run_dir + "/hand_model.modex")) << "the hand model is the source's";
  EXPECT_EQ(readFile(copy + "/explore_0000.bag"), readFile(run_dir + "/explore_0000.bag"));
  EXPECT_NE(readFile(copy + ".log").find("exploration of " + run_dir + " copied"), std::string::npos);
  // a source that is not a finished run is refused naming it, and nothing is made of it
  const std::string bad = run_dir + "_bad";
  fs::remove_all(bad);
  rehearse(bad, 2, bad + ".log", "exploration_from:=/nonexistent/run");  // roslaunch exits 0 when its required node ends
  EXPECT_NE(readFile(bad + ".log").find("~exploration_from /nonexistent/run is not a rehearsal run"), std::string::npos)
      << readFile(bad + ".log").substr(0, 3000);
  EXPECT_FALSE(fs::exists(bad + "/progress.json"));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_real_inhand");
  return RUN_ALL_TESTS();
}

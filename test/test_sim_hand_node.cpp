// rostest for sim_hand_node: rate, get_info, reset, lockstep step, bad
// commands and faults, through ROS as a user would call them.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <atomic>
#include <cmath>
#include <limits>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/ResetHand.h"
#include "modex/SetActuatorFault.h"
#include "modex/StepHand.h"
#include "ros_test_wait.h"

namespace {

template <typename Srv>
Srv call(const std::string& name, Srv srv = Srv()) {
  ros::ServiceClient client = ros::NodeHandle().serviceClient<Srv>(name);
  EXPECT_TRUE(client.waitForExistence(ros::Duration(30))) << name;
  EXPECT_TRUE(client.call(srv)) << name;
  return srv;
}

modex::StepHand step(const std::vector<double>& action, int steps, const std::string& setting = "sequential") {
  modex::StepHand s;
  s.request.action = action;
  s.request.steps = steps;
  s.request.setting = setting;
  return call("/ls/step", s);
}

void expectSameState(const modex::HandState& a, const modex::HandState& b) {
  ASSERT_EQ(a.fingertips.size(), b.fingertips.size());
  for (size_t k = 0; k < a.fingertips.size(); ++k) {
    EXPECT_EQ(a.fingertips[k].x, b.fingertips[k].x);
    EXPECT_EQ(a.fingertips[k].y, b.fingertips[k].y);
    EXPECT_EQ(a.fingertips[k].z, b.fingertips[k].z);
  }
  EXPECT_EQ(a.joint_positions, b.joint_positions);
}

double tipDistance(const modex::HandState& a, const modex::HandState& b) {
  double d = 0;
  for (size_t k = 0; k < a.fingertips.size(); ++k) {
    d += std::hypot(a.fingertips[k].x - b.fingertips[k].x, a.fingertips[k].y - b.fingertips[k].y,
                    a.fingertips[k].z - b.fingertips[k].z);
  }
  return d;
}

}  // namespace

TEST(SimHandNode, GetInfoReportsTheHandsDims) {
  const auto info = call<modex::GetHandInfo>("/rt/get_info").response;
  EXPECT_EQ(info.name, "allegro");
  EXPECT_EQ(info.state_dim, 12);
  EXPECT_EQ(info.action_dim, 16);
  EXPECT_EQ(info.joint_dim, 16);
  EXPECT_EQ(info.actuator_names.size(), 16u);
  EXPECT_EQ(info.fingertip_names.size(), 4u);
  EXPECT_EQ(info.skip_frames_sequential, 10);
  EXPECT_DOUBLE_EQ(info.timestep, 0.002);
  EXPECT_NE(info.yaml.find("name: allegro"), std::string::npos);
  const auto myo = call<modex::GetHandInfo>("/ls/get_info").response;
  EXPECT_EQ(myo.action_dim, 39);
  EXPECT_EQ(myo.joint_dim, 23);
}

TEST(SimHandNode, RealtimeModePublishesAtTheControlRate) {
  std::atomic<int> count{0};
  modex::HandState last;
  ros::NodeHandle nh;
  ros::Subscriber sub = nh.subscribe<modex::HandState>("/rt/state", 100, [&](const modex::HandState::ConstPtr& m) {
    ++count;
    last = *m;
  });
  ASSERT_TRUE(modex_test::waitUntil([&] {
    ros::spinOnce();
    return count > 0;
  }, 10.0)) << "no /rt/state within 10 s";  // connected
  count = 0;
  const ros::WallTime t0 = ros::WallTime::now();
  while ((ros::WallTime::now() - t0).toSec() < 3.0) {
    ros::spinOnce();
    ros::WallDuration(0.002).sleep();
  }
  const double rate = count / (ros::WallTime::now() - t0).toSec();
  EXPECT_NEAR(rate, 50.0, 12.0) << "allegro sequential: 10 frames x 2 ms per control step";
  EXPECT_EQ(last.hand, "allegro");
  EXPECT_EQ(last.header.frame_id, "palm");
  EXPECT_EQ(last.fingertips.size(), 4u);
  EXPECT_EQ(last.joint_positions.size(), 16u);
}

TEST(SimHandNode, RealtimeModeRefusesLockstepStep) {
  modex::StepHand s;
  s.request.steps = 1;
  s = call("/rt/step", s);
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("lockstep"), std::string::npos) << s.response.message;
}

TEST(SimHandNode, LockstepEpisodesAreExactlyRepeatable) {
  std::vector<double> a(39);
  for (size_t i = 0; i < a.size(); ++i) a[i] = std::sin(1.7 * i);
  modex::ResetHand r;
  r.request.seed = 3;
  r = call("/ls/reset", r);
  ASSERT_TRUE(r.response.success);
  const double t_reset = r.response.state.header.stamp.toSec();
  const auto first = step(a, 20);
  ASSERT_TRUE(first.response.success) << first.response.message;
  // 20 steps of the hand's sequential step (MyoHand: 25 frames x 2 ms) of simulated time
  const auto info = call<modex::GetHandInfo>("/ls/get_info").response;
  ASSERT_GT(info.skip_frames_sequential, 0);
  EXPECT_NEAR(first.response.state.header.stamp.toSec() - t_reset, 20 * info.skip_frames_sequential * info.timestep, 1e-6);
  EXPECT_NEAR(20 * info.skip_frames_sequential * info.timestep, 1.0, 1e-9) << "MyoHand's step is the paper's 50 ms";
  EXPECT_GT(tipDistance(first.response.state, r.response.state), 1e-3) << "the action should move the hand";
  call("/ls/reset", r);
  const auto second = step(a, 20);
  expectSameState(first.response.state, second.response.state);
  EXPECT_EQ(second.response.state.action, a);
}

TEST(SimHandNode, LockstepQuasiStaticStepHoldsTheActionLonger) {
  modex::ResetHand r = call<modex::ResetHand>("/ls/reset");
  std::vector<double> a(39, 0.0);
  const auto qs = step(a, 1, "quasi_static");
  ASSERT_TRUE(qs.response.success);
  EXPECT_NEAR(qs.response.state.header.stamp.toSec() - r.response.state.header.stamp.toSec(), 0.2, 1e-6);
}

TEST(SimHandNode, BadStepRequestsAreRefusedWithAReason) {
  auto s = step({}, 0);
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("steps"), std::string::npos);
  s = step(std::vector<double>(5, 0.0), 1);
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("5 values"), std::string::npos) << s.response.message;
  std::vector<double> nan(39, 0.0);
  nan[7] = std::numeric_limits<double>::quiet_NaN();
  s = step(nan, 1);
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("action[7]"), std::string::npos) << s.response.message;
  s = step({}, 1, "sideways");
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("sideways"), std::string::npos);
}

TEST(SimHandNode, BadCommandsAreIgnoredAndTheLastValidActionHeld) {
  ros::NodeHandle nh;
  ros::Publisher pub = nh.advertise<modex::HandCommand>("/ls/command", 10, true);
  ASSERT_TRUE(modex_test::waitForSubscriber(pub)) << "sim_hand_node never subscribed to /ls/command";
  modex::HandCommand good;
  good.action.assign(39, 0.25);
  pub.publish(good);
  // the command comes over its own connection, the step over the service's: until it has
  // arrived a step holds the last action
  auto s = step({}, 1);
  for (int i = 0; i < 40 && s.response.success && s.response.state.action != good.action; ++i) {
    ros::WallDuration(0.25).sleep();
    s = step({}, 1);
  }
  ASSERT_TRUE(s.response.success);
  EXPECT_EQ(s.response.state.action, good.action);
  for (auto bad_value : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    modex::HandCommand bad = good;
    bad.action[0] = bad_value;
    pub.publish(bad);
    modex::HandCommand short_cmd;
    short_cmd.action.assign(3, 1.0);
    pub.publish(short_cmd);
    ros::WallDuration(0.5).sleep();
    s = step({}, 1);
    EXPECT_EQ(s.response.state.action, good.action);
    for (const auto& p : s.response.state.fingertips) EXPECT_TRUE(std::isfinite(p.x + p.y + p.z));
  }
}

TEST(SimHandNode, FaultsChangeTheMotionAsSpecified) {
  std::vector<double> curl(39, -1.0);
  for (int i : {8, 12}) curl[i] = 1.0;  // FDS2, FDP2: flex the index
  modex::ResetHand r;
  call("/ls/reset", r);
  const auto healthy = step(curl, 40);

  modex::SetActuatorFault f;
  f.request.actuator = "FDP2";
  f.request.fault = "broken";
  f = call("/ls/set_fault", f);
  ASSERT_TRUE(f.response.success) << f.response.message;
  call("/ls/reset", r);
  const auto broken = step(curl, 40);
  EXPECT_GT(tipDistance(healthy.response.state, broken.response.state), 0.003);

  f.request.actuator = "*";
  f.request.fault = "none";
  ASSERT_TRUE(call("/ls/set_fault", f).response.success);
  call("/ls/reset", r);
  expectSameState(healthy.response.state, step(curl, 40).response.state);

  f.request.actuator = "NOPE";
  f.request.fault = "broken";
  f = call("/ls/set_fault", f);
  EXPECT_FALSE(f.response.success);
  EXPECT_NE(f.response.message.find("NOPE"), std::string::npos);
  f.request.actuator = "FDP2";
  f.request.fault = "fatigue";
  f.request.scale = 2.0;
  EXPECT_FALSE(call("/ls/set_fault", f).response.success);
  f.request.fault = "melted";
  EXPECT_FALSE(call("/ls/set_fault", f).response.success);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_sim_hand_node");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}

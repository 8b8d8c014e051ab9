// rostest for xhand_bridge_node against xhand_emulator_node on a pty: the
// hand interface as the explorer and planner use it, faults seen in the
// diagnostics, unplug and reconnect, watchdog and e-stop.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/String.h>
#include <std_srvs/SetBool.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <mutex>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/core/hand_description.h"
#include "modex/core/urdf_kinematics.h"
#include "modex/xhand/bridge.h"

namespace {

struct Watch {
  std::mutex m;
  modex::HandState state;
  int states = 0;
  sensor_msgs::JointState truth;
  std::string mode;
  std::map<std::string, diagnostic_msgs::DiagnosticStatus> diag;  // by the task's name: link, joints, control
  int diag_updates = 0;
  ros::Subscriber subs[4];

  Watch() {
    ros::NodeHandle nh;
    subs[0] = nh.subscribe<modex::HandState>("/hand/state", 50, [this](const modex::HandState::ConstPtr& s) {
      std::lock_guard<std::mutex> l(m);
      state = *s;
      ++states;
    });
    subs[1] = nh.subscribe<sensor_msgs::JointState>("/hand/xhand_emulator/joint_states", 10,
                                                    [this](const sensor_msgs::JointState::ConstPtr& s) {
                                                      std::lock_guard<std::mutex> l(m);
                                                      truth = *s;
                                                    });
    subs[2] = nh.subscribe<std_msgs::String>("/hand/xhand_emulator/mode", 10, [this](const std_msgs::String::ConstPtr& s) {
      std::lock_guard<std::mutex> l(m);
      mode = s->data;
    });
    subs[3] = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics", 50, [this](const diagnostic_msgs::DiagnosticArray::ConstPtr& a) {
          std::lock_guard<std::mutex> l(m);
          for (const auto& s : a->status) {
            const auto colon = s.name.rfind(": ");
            if (s.name.find("xhand_bridge") == std::string::npos || colon == std::string::npos) continue;
            diag[s.name.substr(colon + 2)] = s;
          }
          ++diag_updates;
        });
  }

  std::string value(const std::string& task, const std::string& key) {
    std::lock_guard<std::mutex> l(m);
    for (const auto& kv : diag[task].values) {
      if (kv.key == key) return kv.value;
    }
    return "";
  }
  double number(const std::string& task, const std::string& key) {
    const std::string v = value(task, key);
    return v.empty() ? -1.0 : std::stod(v);
  }
  int stateCount() {
    std::lock_guard<std::mutex> l(m);
    return states;
  }
};

Watch* watch = nullptr;

// Spins (publishing `tick` each 50 ms if given) until cond() or the timeout.
bool waitUntil(const std::function<bool()>& cond, double timeout, const std::function<void()>& tick = {}) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(timeout);
  while (ros::WallTime::now() < end) {
    if (tick) tick();
    ros::spinOnce();
    if (cond()) return true;
    ros::WallDuration(0.05).sleep();
  }
  return false;
}

ros::Publisher& commandPub() {
  static ros::Publisher pub = ros::NodeHandle().advertise<modex::HandCommand>("/hand/command", 10);
  return pub;
}

void sendAction(double v) {
  modex::HandCommand c;
  c.action.assign(12, v);
  commandPub().publish(c);
}

void setFault(const std::string& name, double v) { ros::param::set("/hand/xhand_emulator/fault/" + name, v); }
void setFault(const std::string& name, bool v) { ros::param::set("/hand/xhand_emulator/fault/" + name, v); }

bool estop(bool on) {
  std_srvs::SetBool s;
  s.request.data = on;
  ros::ServiceClient c = ros::NodeHandle().serviceClient<std_srvs::SetBool>("/hand/estop");
  EXPECT_TRUE(c.waitForExistence(ros::Duration(20)));
  return c.call(s) && s.response.success;
}

}  // namespace

TEST(XhandBridgeNode, GetInfoDescribesTheXhand) {
  ros::ServiceClient c = ros::NodeHandle().serviceClient<modex::GetHandInfo>("/hand/get_info");
  ASSERT_TRUE(c.waitForExistence(ros::Duration(30)));
  modex::GetHandInfo info;
  ASSERT_TRUE(c.call(info));
  EXPECT_EQ(info.response.name, "xhand");
  EXPECT_EQ(info.response.action_dim, 12);
  EXPECT_EQ(info.response.state_dim, 15);
  ASSERT_EQ(info.response.joint_names.size(), 12u);
  EXPECT_EQ(info.response.joint_names[3], "index_bend");
  EXPECT_NEAR(info.response.timestep, 1.0 / (20 * 50), 1e-12) << "20 Hz, 50 sequential skip frames";
}

TEST(XhandBridgeNode, StateArrivesWithFiniteFingertipsMatchingForwardKinematics) {
  ASSERT_TRUE(waitUntil([] { return watch->stateCount() >= 5; }, 30.0)) << "no state from the bridge";
  modex::HandState s;
  {
    std::lock_guard<std::mutex> l(watch->m);
    s = watch->state;
  }
  EXPECT_EQ(s.hand, "xhand");
  EXPECT_EQ(s.header.frame_id, "right_hand_link");
  ASSERT_EQ(s.fingertips.size(), 5u);
  ASSERT_EQ(s.joint_positions.size(), 12u);
  const modex::HandDescription d = modex::loadHand("xhand");
  modex::UrdfKinematics fk(d.urdf_path);
  std::map<std::string, double> q;
  for (size_t j = 0; j < 12; ++j) {
    ASSERT_TRUE(std::isfinite(s.joint_positions[j]));
    q[s.joint_names[j]] = s.joint_positions[j];
  }
  for (size_t k = 0; k < 5; ++k) {
    const auto& p = s.fingertips[k];
    ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    const Eigen::Vector3d e = fk.linkPose(d.fingertips[k], d.hand_frame, q).translation();
    EXPECT_NEAR(p.x, e.x(), 1e-9);
    EXPECT_NEAR(p.y, e.y(), 1e-9);
    EXPECT_NEAR(p.z, e.z(), 1e-9);
  }
  EXPECT_GT(std::abs(s.fingertips[1].z), 0.05) << "a real fingertip, not a zero-filled one";
}

TEST(XhandBridgeNode, CommandMovesTheEmulatedJointsToTheTargets) {
  const auto model = modex::xhand::XhandModel::load(modex::loadHand("xhand"));
  const double a = 0.2;
  auto err = [&] {
    std::lock_guard<std::mutex> l(watch->m);
    if (watch->truth.position.size() != 12u) return 1e9;
    double worst = 0;
    for (size_t j = 0; j < 12; ++j) {
      const double target = model.limits[j].lower + 0.5 * (a + 1.0) * (model.limits[j].upper - model.limits[j].lower);
      worst = std::max(worst, std::abs(watch->truth.position[j] - target));
    }
    return worst;
  };
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  const double before = err();
  EXPECT_TRUE(waitUntil([&] { return err() < 0.05; }, 10.0, [&] { sendAction(a); }))
      << "worst joint error " << err() << " rad (before: " << before << ")";
  EXPECT_TRUE(waitUntil([] { return watch->mode == "position"; }, 2.0, [&] { sendAction(a); }));
  // the bridge reports what the emulator has
  std::lock_guard<std::mutex> l(watch->m);
  for (size_t j = 0; j < 12; ++j) EXPECT_NEAR(watch->state.joint_positions[j], watch->truth.position[j], 0.05);
  for (double v : watch->state.action) EXPECT_NEAR(v, a, 1e-6);
}

TEST(XhandBridgeNode, WatchdogHoldsThenGoesPowerlessWhenCommandsStop) {
  sendAction(0.0);
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "state") == "hold"; }, 3.0));
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "state") == "powerless"; }, 3.0));
  EXPECT_TRUE(waitUntil([] { return watch->mode == "powerless"; }, 2.0));
}

TEST(XhandBridgeNode, BadCommandsAreRefusedAndCounted) {
  const double before = watch->number("control", "refused_commands");
  modex::HandCommand c;
  c.action.assign(12, 0.0);
  c.action[5] = std::numeric_limits<double>::quiet_NaN();
  commandPub().publish(c);
  c.action[5] = 1.5;
  commandPub().publish(c);
  c.action.assign(3, 0.0);
  commandPub().publish(c);
  EXPECT_TRUE(waitUntil([&] { return watch->number("control", "refused_commands") >= before + 3; }, 3.0))
      << watch->number("control", "refused_commands");
  EXPECT_NE(watch->value("control", "last_refusal").find("values"), std::string::npos);
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless") << "nothing refused reached the hand";
}

TEST(XhandBridgeNode, GarbageAndCrcFaultsAreCountedAndDoNotCrash) {
  setFault("corrupt", 0.3);
  setFault("garbage", 0.3);
  setFault("truncate", 0.2);
  const int before = watch->stateCount();
  ros::WallDuration(3.0).sleep();
  ros::spinOnce();
  EXPECT_TRUE(waitUntil([] {
    return watch->number("link", "crc_errors") > 0 && watch->number("link", "garbage_bytes") > 0 &&
           watch->number("link", "truncated_frames") > 0;
  }, 5.0)) << "crc " << watch->value("link", "crc_errors") << " garbage " << watch->value("link", "garbage_bytes")
           << " truncated " << watch->value("link", "truncated_frames");
  setFault("corrupt", 0.0);
  setFault("garbage", 0.0);
  setFault("truncate", 0.0);
  EXPECT_GT(watch->stateCount() - before, 10) << "valid replies keep coming between the bad ones";
  {
    std::lock_guard<std::mutex> l(watch->m);
    for (const auto& p : watch->state.fingertips) EXPECT_TRUE(std::isfinite(p.x + p.y + p.z));
  }
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "True"; }, 5.0));
}

TEST(XhandBridgeNode, ErrorWordsAndTemperaturesAreReported) {
  auto level = [](const std::string& task) {
    std::lock_guard<std::mutex> l(watch->m);
    return static_cast<int>(watch->diag[task].level);
  };
  ros::param::set("/hand/xhand_emulator/fault/error_joint", 4);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::ERROR; }, 5.0));
  EXPECT_NE(watch->value("joints", "error_words").find("joint 0x0004"), std::string::npos)
      << watch->value("joints", "error_words");
  ros::param::set("/hand/xhand_emulator/fault/error_joint", 0);
  setFault("temperature", 85.0);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::WARN; }, 5.0));
  EXPECT_EQ(watch->number("joints", "max_temperature"), 85);
  setFault("temperature", 35.0);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::OK; }, 5.0));
}

TEST(XhandBridgeNode, AHandThatStopsAnsweringTimesOutAndIsReconnected) {
  const double timeouts = watch->number("link", "timeouts");
  setFault("mute", true);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "False"; }, 5.0));
  EXPECT_GE(watch->number("link", "timeouts"), timeouts + 5);
  EXPECT_NE(watch->value("link", "last_error").find("no reply from hand 3"), std::string::npos)
      << watch->value("link", "last_error");
  setFault("mute", false);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "True"; }, 10.0));
}

TEST(XhandBridgeNode, UnplugIsReportedAndTheBridgeReconnects) {
  const double connects = watch->number("link", "connects");
  ASSERT_GE(connects, 1);
  setFault("unplugged", true);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "False"; }, 5.0));
  {
    std::lock_guard<std::mutex> l(watch->m);
    EXPECT_EQ(watch->diag["link"].level, diagnostic_msgs::DiagnosticStatus::ERROR);
  }
  const int during = watch->stateCount();
  ros::WallDuration(1.0).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->stateCount(), during) << "no state while the hand is gone";
  setFault("unplugged", false);
  EXPECT_TRUE(waitUntil([&] { return watch->value("link", "connected") == "True"; }, 10.0));
  EXPECT_GE(watch->number("link", "connects"), connects + 1);
  EXPECT_TRUE(waitUntil([&] { return watch->stateCount() > during + 5; }, 5.0)) << "state resumes";
}

TEST(XhandBridgeNode, EstopLatchesPowerlessUntilReleasedAndCommanded) {
  auto streaming = [] { sendAction(-0.2); };
  ASSERT_TRUE(waitUntil([] { return watch->mode == "position"; }, 5.0, streaming));
  ASSERT_TRUE(estop(true));
  EXPECT_TRUE(waitUntil([] { return watch->mode == "powerless"; }, 3.0, streaming)) << "commands keep flowing";
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "estop") == "True"; }, 3.0, streaming));
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless");
  ASSERT_TRUE(estop(false));
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless") << "release alone does not move the hand";
  EXPECT_TRUE(waitUntil([] { return watch->mode == "position"; }, 3.0, streaming));
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_xhand_bridge");
  ros::NodeHandle nh;
  Watch w;
  watch = &w;
  return RUN_ALL_TESTS();
}

// xhand_emulator_node: an emulated XHAND1 on a pseudo-terminal, so that
// xhand_bridge_node can be run (and tested) with no hand attached. It points
// ~link (a symlink) at the pty's slave, prints the slave's path and
// publishes it on ~slave_path; the bridge takes ~link as its ~device.
//
// Faults are parameters, read while running (rosparam set them):
//   ~fault/corrupt, ~fault/drop, ~fault/truncate, ~fault/garbage  probabilities per reply
//   ~fault/delay_ms, ~fault/mute, ~fault/error_joint, ~fault/answer_as (-1: own id),
//   ~fault/temperature, ~fault/unplugged (true: the pty is closed, as a pulled cable),
//   ~fault/zero_state (CRC-valid all-zero state replies), ~fault/nan_joint (0..11: that
//   joint's position NaN; -1: none), ~fault/position_offset (rad added to every position).
// Faults set before start-up apply from the first byte (e.g. a hand mute from the start).
// Ground truth: ~joint_states (the emulated joints), ~mode (powerless/position) and
// ~bad_targets (joint targets received non-finite or outside the joints' ranges).
// ~scene (cube | orange | cylinder): the emulated hand holds that object
// (models/xhand/scene_<object>.xml), whose pose, not on the wire, is ground truth
// on ~object_truth (geometry_msgs/PoseStamped, ~world_frame): for evaluation and
// sim_camera_node only.
#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/String.h>
#include <std_msgs/UInt64.h>

#include <atomic>
#include <thread>

#include "modex/core/error.h"
#include "modex/core/object_scene.h"
#include "modex/xhand/emulator.h"

namespace modex {

using namespace modex::xhand;

class XhandEmulatorNode {
 public:
  XhandEmulatorNode(ros::NodeHandle& pnh) : pnh_(pnh) {
    const std::string root = pnh.param<std::string>("package_root", defaultPackageRoot());
    HandDescription hand = loadHand(pnh.param<std::string>("hand", "xhand"), root);
    const std::string scene = pnh.param<std::string>("scene", "");
    if (!scene.empty()) {
      if (hand.name != "xhand") throw Error("parameter ~scene '" + scene + "' is on the XHAND, not '" + hand.name + "'");
      hand.mjcf_path = objectScenePath(scene, root);  // unknown: the error lists the known ones
    }
    world_frame_ = pnh.param<std::string>("world_frame", "world");
    const int id = pnh.param("hand_id", 0);
    if (id < 0 || id > 253) throw Error("parameter ~hand_id must be 0..253, got " + std::to_string(id));
    const std::string link = pnh.param<std::string>("link", "");
    if (link.empty()) throw Error("parameter ~link is empty: give the path the bridge will open, e.g. /tmp/xhand");
    emulator_ = std::make_unique<Emulator>(hand, static_cast<std::uint8_t>(id),
                                           static_cast<std::uint64_t>(pnh.param("seed", 1)));
    pty_ = std::make_unique<PtyDevice>(link);
    pty_->open();
    path_pub_ = pnh.advertise<std_msgs::String>("slave_path", 1, true);
    joint_pub_ = pnh.advertise<sensor_msgs::JointState>("joint_states", 10);
    mode_pub_ = pnh.advertise<std_msgs::String>("mode", 10, true);
    bad_pub_ = pnh.advertise<std_msgs::UInt64>("bad_targets", 1, true);
    if (!scene.empty()) truth_pub_ = pnh.advertise<geometry_msgs::PoseStamped>("object_truth", 10, true);
    readFaults();  // before the first byte is served
    announce();
    timer_ = pnh.createTimer(ros::Duration(0.05), &XhandEmulatorNode::onTimer, this);
    server_ = std::thread([this] { serve(); });
  }

  ~XhandEmulatorNode() {
    stop_ = true;
    if (server_.joinable()) server_.join();
  }

 private:
  void announce() {
    std::printf("xhand_emulator_node: hand id %d on %s (link %s)\n", emulator_->handId(), pty_->slavePath().c_str(),
                pty_->link().c_str());
    std::fflush(stdout);
    std_msgs::String s;
    s.data = pty_->slavePath();
    path_pub_.publish(s);
  }

  // The serial line: only this thread opens, closes and serves the pty.
  void serve() {
    bool was_open = true;
    while (!stop_) {
      try {
        if (unplugged_ && pty_->isOpen()) pty_->close();
        if (!unplugged_ && !pty_->isOpen()) pty_->open();
        if (!pty_->isOpen()) {
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
        } else {
          emulator_->serve(*pty_, 10);
        }
      } catch (const std::exception& e) {
        ROS_ERROR_THROTTLE(1.0, "xhand_emulator_node: %s", e.what());
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      const bool open = pty_->isOpen();
      if (open != was_open) {
        replugged_ = open;
        changed_ = true;
        was_open = open;
      }
    }
  }

  void readFaults() {
    EmulatorFaults f;
    pnh_.getParamCached("fault/corrupt", f.corrupt);
    pnh_.getParamCached("fault/drop", f.drop);
    pnh_.getParamCached("fault/truncate", f.truncate);
    pnh_.getParamCached("fault/garbage", f.garbage);
    pnh_.getParamCached("fault/delay_ms", f.delay_ms);
    pnh_.getParamCached("fault/mute", f.mute);
    int error_joint = 0;
    pnh_.getParamCached("fault/error_joint", error_joint);
    f.error_joint = static_cast<std::uint16_t>(error_joint);
    pnh_.getParamCached("fault/answer_as", f.answer_as);
    pnh_.getParamCached("fault/temperature", f.temperature);
    pnh_.getParamCached("fault/zero_state", f.zero_state);
    pnh_.getParamCached("fault/nan_joint", f.nan_joint);
    pnh_.getParamCached("fault/position_offset", f.position_offset);
    emulator_->setFaults(f);
    bool unplug = false;
    pnh_.getParamCached("fault/unplugged", unplug);
    if (unplug != unplugged_) ROS_WARN("xhand_emulator_node: %s", unplug ? "unplugged" : "plugged back in");
    unplugged_ = unplug;
  }

  void onTimer(const ros::TimerEvent&) {
    readFaults();
    if (changed_.exchange(false) && replugged_) announce();

    const auto q = emulator_->jointPositions();
    sensor_msgs::JointState js;
    js.header.stamp = ros::Time::now();
    for (int j = 0; j < kJoints; ++j) js.name.emplace_back(kJointNames[j]);
    js.position = q;
    joint_pub_.publish(js);
    Eigen::Isometry3d T;
    if (truth_pub_ && emulator_->objectPose(&T)) {
      geometry_msgs::PoseStamped p;
      p.header.stamp = js.header.stamp;
      p.header.frame_id = world_frame_;
      p.pose.position.x = T.translation().x();
      p.pose.position.y = T.translation().y();
      p.pose.position.z = T.translation().z();
      const Eigen::Quaterniond q(T.linear());
      p.pose.orientation.w = q.w();
      p.pose.orientation.x = q.x();
      p.pose.orientation.y = q.y();
      p.pose.orientation.z = q.z();
      truth_pub_.publish(p);
    }
    const EmulatorStats stats = emulator_->stats();
    if (stats.bad_targets != last_bad_ || !bad_published_) {
      std_msgs::UInt64 b;
      b.data = stats.bad_targets;
      bad_pub_.publish(b);
      last_bad_ = stats.bad_targets;
      bad_published_ = true;
    }
    const std::uint16_t mode = stats.last_mode;
    if (mode != last_mode_) {
      std_msgs::String m;
      m.data = modeName(mode);
      mode_pub_.publish(m);
      last_mode_ = mode;
    }
  }

  ros::NodeHandle pnh_;
  std::unique_ptr<Emulator> emulator_;
  std::unique_ptr<PtyDevice> pty_;
  std::thread server_;
  std::atomic<bool> stop_{false}, unplugged_{false}, changed_{false}, replugged_{false};
  int last_mode_ = -1;
  std::uint64_t last_bad_ = 0;
  bool bad_published_ = false;
  ros::Publisher path_pub_, joint_pub_, mode_pub_, bad_pub_, truth_pub_;
  std::string world_frame_;
  ros::Timer timer_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "xhand_emulator");
  ros::NodeHandle pnh("~");
  try {
    modex::XhandEmulatorNode node(pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("xhand_emulator_node: %s", e.what());
    return 1;
  }
  return 0;
}

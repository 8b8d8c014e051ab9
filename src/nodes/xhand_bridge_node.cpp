// xhand_bridge_node: a real Robotera XHAND1 behind the hand interface that
// sim_hand_node serves (state, joint_states, command, get_info), so
// exploration, training and planning run on it unchanged. Adds an e-stop
// service and diagnostics. All logic (mapping, limits, watchdog, validation,
// reconnect) is modex::xhand::XhandBridge; this node moves parameters and
// messages. docs/xhand.md lists the parameters.
#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_srvs/SetBool.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <chrono>

#include "modex/HandCommand.h"
#include "modex/core/error.h"
#include "modex/ros/conversions.h"
#include "modex/xhand/bridge.h"

namespace modex {

using namespace modex::xhand;

class XhandBridgeNode {
 public:
  XhandBridgeNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : updater_(nh, pnh) {
    const std::string hand_name = pnh.param<std::string>("hand", "xhand");
    const std::string root = pnh.param<std::string>("package_root", defaultPackageRoot());
    description_ = loadHand(hand_name, root);
    rate_ = pnh.param("rate", 10.0);
    if (!(rate_ > 0 && rate_ <= 1000)) throw Error("parameter ~rate must be in (0, 1000] Hz, got " + std::to_string(rate_));
    max_temperature_ = pnh.param("max_temperature", 70.0);

    BridgeConfig cfg;
    const int hand_id = pnh.param("hand_id", 0);
    if (hand_id < 0 || hand_id > 255 || hand_id == kHostId) {
      throw Error("parameter ~hand_id must be 0..253, or 255 to accept any hand; got " + std::to_string(hand_id));
    }
    cfg.client.hand_id = static_cast<std::uint8_t>(hand_id);
    cfg.client.reply_timeout_ms = static_cast<int>(1000.0 * pnh.param("reply_timeout", 0.05));
    cfg.client.dead_after_timeouts = pnh.param("dead_after_timeouts", 5);
    cfg.client.backoff_initial = pnh.param("reconnect_backoff", 0.2);
    cfg.client.backoff_max = pnh.param("reconnect_backoff_max", 5.0);
    cfg.gains.kp = static_cast<std::int16_t>(intParam(pnh, "kp", 300, 0, 32767));
    cfg.gains.ki = static_cast<std::int16_t>(intParam(pnh, "ki", 0, 0, 32767));
    cfg.gains.kd = static_cast<std::int16_t>(intParam(pnh, "kd", 0, 0, 32767));
    cfg.gains.tor_max = static_cast<std::uint16_t>(intParam(pnh, "tor_max", 350, 0, 65535));
    const std::string mode = pnh.param<std::string>("mode", "position");
    if (mode == "position") {
      cfg.gains.mode = kModePosition;
    } else if (mode == "powerful") {
      cfg.gains.mode = kModePowerful;
    } else {
      throw Error("parameter ~mode is '" + mode + "' (expected position or powerful)");
    }
    cfg.watchdog_timeout = pnh.param("watchdog_timeout", 0.5);
    cfg.hold_time = pnh.param("hold_time", 1.0);
    cfg.position_margin = pnh.param("position_margin", 0.3);
    if (cfg.client.reply_timeout_ms >= 1000.0 / rate_) {
      throw Error("parameter ~reply_timeout must be shorter than the control period 1/~rate");
    }

    const std::string transport = pnh.param<std::string>("transport", "serial");
    std::unique_ptr<Transport> link;
    if (transport == "serial") {
      SerialConfig s;
      s.device = pnh.param<std::string>("device", "/dev/ttyUSB0");
      s.baud = pnh.param("baud", 3000000);
      s.rs485 = pnh.param("rs485", false);
      link = std::make_unique<SerialTransport>(s);
    } else if (transport == "can") {
      if (hand_id == kBroadcastId) throw Error("~transport can needs an explicit ~hand_id (its CAN ids derive from it)");
      const std::string iface = pnh.param<std::string>("can_interface", "can0");
      link = std::make_unique<CanTransport>(std::make_unique<SocketCanLink>(iface, kCanIdToHost + hand_id),
                                            kCanIdToHand + hand_id);
    } else {
      throw Error("parameter ~transport is '" + transport + "' (expected serial or can)");
    }
    bridge_ = std::make_unique<XhandBridge>(description_, std::move(link), cfg);

    state_pub_ = nh.advertise<modex::HandState>("state", 10, true);
    joint_pub_ = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
    command_sub_ = nh.subscribe("command", 10, &XhandBridgeNode::onCommand, this);
    services_.push_back(nh.advertiseService("get_info", &XhandBridgeNode::onGetInfo, this));
    services_.push_back(nh.advertiseService("estop", &XhandBridgeNode::onEstop, this));

    publishHandFrame(pnh.param<std::string>("world_frame", "world"));

    updater_.setHardwareID("xhand id " + std::to_string(hand_id) + " on " + bridge_->client().transport().describe());
    updater_.add("link", this, &XhandBridgeNode::diagnoseLink);
    updater_.add("joints", this, &XhandBridgeNode::diagnoseJoints);
    updater_.add("control", this, &XhandBridgeNode::diagnoseControl);
    ROS_INFO("xhand_bridge_node: %s, hand id %d, %.1f Hz, watchdog %.2f s", 
             bridge_->client().transport().describe().c_str(), hand_id, rate_, cfg.watchdog_timeout);
  }

  void run() {
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / rate_));
    auto next = clock::now() + period;
    bool was_connected = false;
    while (ros::ok()) {
      for (auto now = clock::now(); now < next; now = clock::now()) {
        ros::getGlobalCallbackQueue()->callAvailable(
            ros::WallDuration(std::chrono::duration<double>(next - now).count()));
      }
      next += period;
      const auto reading = bridge_->cycle();
      const auto& link = bridge_->client().stats();
      if (link.connected != was_connected) {
        if (link.connected) {
          ROS_INFO("xhand_bridge_node: connected (firmware '%s')", link.version.c_str());
        } else {
          ROS_WARN("xhand_bridge_node: link lost: %s; reconnecting with backoff", link.last_error.c_str());
        }
        was_connected = link.connected;
      } else if (!link.connected) {
        ROS_WARN_THROTTLE(5.0, "xhand_bridge_node: no hand: %s", link.last_error.c_str());
      }
      if (reading) publish(*reading);
      updater_.update();
      if (clock::now() > next + 10 * period) next = clock::now() + period;  // fell far behind: don't burst
    }
  }

 private:
  static int intParam(ros::NodeHandle& pnh, const std::string& name, int def, int lo, int hi) {
    const int v = pnh.param(name, def);
    if (v < lo || v > hi) {
      throw Error("parameter ~" + name + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                  std::to_string(v));
    }
    return v;
  }

  // As sim_hand_node does: the hand's root fixed in the world (here at the
  // origin), and "fingertips_center", the fingertips' mean at the mid-range
  // pose (the zero action), which the rviz config looks at.
  void publishHandFrame(const std::string& world_frame) {
    geometry_msgs::TransformStamped t;
    t.header.stamp = ros::Time::now();
    t.header.frame_id = world_frame;
    t.child_frame_id = description_.hand_frame;
    t.transform.rotation.w = 1.0;
    Joints mid{};
    for (int j = 0; j < kJoints; ++j) mid[j] = 0.5 * (bridge_->model().limits[j].lower + bridge_->model().limits[j].upper);
    const Eigen::VectorXd tips = bridge_->fingertips(mid);
    const auto center = ros_bridge::fingertipsCenterTransform(t.child_frame_id, tips, t.header.stamp);
    static_tf_.sendTransform(std::vector<geometry_msgs::TransformStamped>{t, center});
  }

  void publish(const BridgeReading& r) {
    const ros::Time t = ros::Time::now();
    HandSnapshot s;
    s.time = t.toSec();
    s.fingertips = r.fingertips;
    s.joint_positions = Eigen::Map<const Eigen::VectorXd>(r.positions.data(), kJoints);
    s.action = Eigen::Map<const Eigen::VectorXd>(r.action.data(), kJoints);
    if (!s.fingertips.allFinite() || !s.joint_positions.allFinite()) return;  // validated upstream; belt and braces
    modex::HandState state;
    ros_bridge::fillHandState(description_, bridge_->model().joint_names, s, t, &state);
    state_pub_.publish(state);
    sensor_msgs::JointState joints;
    ros_bridge::fillJointState(bridge_->model().joint_names, s, t, &joints);
    joint_pub_.publish(joints);
  }

  void onCommand(const modex::HandCommand::ConstPtr& msg) {
    std::string why;
    if (!bridge_->command(msg->action, &why)) {
      ROS_WARN_THROTTLE(1.0, "xhand_bridge_node: command refused (%s) [%lu refused so far]", why.c_str(),
                        static_cast<unsigned long>(bridge_->controller().refused()));
    }
  }

  bool onGetInfo(modex::GetHandInfo::Request&, modex::GetHandInfo::Response& res) {
    // a control step of the real hand spans the sequential skip frames, as in simulation
    ros_bridge::fillHandInfo(description_, bridge_->model().joint_names,
                             1.0 / (rate_ * description_.skip_frames_sequential), &res);
    return true;
  }

  bool onEstop(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res) {
    bridge_->setEstop(req.data);
    res.success = true;
    res.message = req.data ? "e-stop engaged: powerless until released and commanded again"
                           : "e-stop released: the hand stays powerless until the next command";
    if (req.data) {
      ROS_WARN("xhand_bridge_node: %s", res.message.c_str());
    } else {
      ROS_INFO("xhand_bridge_node: %s", res.message.c_str());
    }
    return true;
  }

  void diagnoseLink(diagnostic_updater::DiagnosticStatusWrapper& d) {
    const LinkStats& s = bridge_->client().stats();
    const std::uint64_t faults = s.parser.crc_errors + s.parser.truncated + s.timeouts + s.wrong_id;
    if (!s.connected) {
      d.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "disconnected: " + s.last_error);
    } else if (faults > last_link_faults_) {
      d.summary(diagnostic_msgs::DiagnosticStatus::WARN, "link errors since the last report");
    } else {
      d.summary(diagnostic_msgs::DiagnosticStatus::OK, "connected");
    }
    last_link_faults_ = faults;
    d.add("transport", bridge_->client().transport().describe());
    d.add("connected", s.connected);
    d.add("firmware", s.version);
    d.add("answering_id", s.seen_id);
    d.add("requests", s.sent);
    d.add("replies", s.replies);
    d.add("timeouts", s.timeouts);
    d.add("crc_errors", s.parser.crc_errors);
    d.add("truncated_frames", s.parser.truncated);
    d.add("garbage_bytes", s.parser.garbage_bytes);
    d.add("bad_headers", s.parser.bad_headers);
    d.add("oversize_frames", s.parser.oversize);
    d.add("wrong_hand_id", s.wrong_id);
    d.add("bad_payloads", s.bad_payload);
    d.add("rejected_readings", bridge_->rejectedReadings());
    d.add("last_rejection", bridge_->lastRejection());
    d.add("connects", s.connects);
    d.add("disconnects", s.disconnects);
    d.add("open_failures", s.open_failures);
    d.add("last_error", s.last_error);
  }

  void diagnoseJoints(diagnostic_updater::DiagnosticStatusWrapper& d) {
    const auto& raw = bridge_->lastState();
    if (!raw) {
      d.summary(diagnostic_msgs::DiagnosticStatus::STALE, "no reading yet");
      return;
    }
    std::string errors, hot;
    int max_t = -1000;
    for (int j = 0; j < kJoints; ++j) {
      const JointState& js = raw->joints[j];
      max_t = std::max<int>(max_t, js.temperature);
      if (js.temperature > max_temperature_) hot += std::string(hot.empty() ? "" : ", ") + kJointNames[j];
      if (js.error_comm || js.error_joint || js.error_tip) {
        char b[96];
        std::snprintf(b, sizeof b, "%s%s comm 0x%04X joint 0x%04X tip 0x%04X", errors.empty() ? "" : "; ",
                      kJointNames[j], js.error_comm, js.error_joint, js.error_tip);
        errors += b;
      }
      d.add(std::string(kJointNames[j]) + "_temperature", js.temperature);
    }
    d.add("max_temperature", max_t);
    d.add("error_words", errors.empty() ? std::string("none") : errors);
    if (!errors.empty()) {
      d.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "error words set: " + errors);
    } else if (!hot.empty()) {
      d.summary(diagnostic_msgs::DiagnosticStatus::WARN, "over " + std::to_string(max_temperature_) + " degC: " + hot);
    } else {
      d.summary(diagnostic_msgs::DiagnosticStatus::OK, "joints OK, max " + std::to_string(max_t) + " degC");
    }
  }

  void diagnoseControl(diagnostic_updater::DiagnosticStatusWrapper& d) {
    const Controller& c = bridge_->controller();
    const char* state = controlStateName(c.state());
    if (c.estop()) {
      d.summary(diagnostic_msgs::DiagnosticStatus::WARN, "e-stop engaged: powerless");
    } else if (c.refused() > last_refused_) {
      d.summary(diagnostic_msgs::DiagnosticStatus::WARN, std::string("commands refused: ") + c.lastRefusal());
    } else {
      d.summary(diagnostic_msgs::DiagnosticStatus::OK, std::string("control ") + state);
    }
    last_refused_ = c.refused();
    d.add("state", state);
    d.add("estop", c.estop());
    d.add("refused_commands", c.refused());
    d.add("last_refusal", c.lastRefusal());
  }

  HandDescription description_;
  std::unique_ptr<XhandBridge> bridge_;
  double rate_ = 10.0, max_temperature_ = 70.0;
  std::uint64_t last_link_faults_ = 0, last_refused_ = 0;
  diagnostic_updater::Updater updater_;
  ros::Publisher state_pub_, joint_pub_;
  ros::Subscriber command_sub_;
  std::vector<ros::ServiceServer> services_;
  tf2_ros::StaticTransformBroadcaster static_tf_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "xhand_bridge");
  ros::NodeHandle nh, pnh("~");
  try {
    modex::XhandBridgeNode node(nh, pnh);
    node.run();
  } catch (const std::exception& e) {
    ROS_FATAL("xhand_bridge_node: %s", e.what());
    return 1;
  }
  return 0;
}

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
#include <cmath>
#include <type_traits>

#include "modex/HandCommand.h"
#include "modex/core/error.h"
#include "modex/ros/conversions.h"
#include "modex/xhand/bridge.h"

namespace modex {

using namespace modex::xhand;

namespace {

const char* xmlRpcTypeName(const XmlRpc::XmlRpcValue& v) {
  switch (v.getType()) {
    case XmlRpc::XmlRpcValue::TypeBoolean: return "a boolean";
    case XmlRpc::XmlRpcValue::TypeInt: return "an integer";
    case XmlRpc::XmlRpcValue::TypeDouble: return "a floating-point number";
    case XmlRpc::XmlRpcValue::TypeString: return "a string";
    case XmlRpc::XmlRpcValue::TypeDateTime: return "a date";
    case XmlRpc::XmlRpcValue::TypeBase64: return "binary data";
    case XmlRpc::XmlRpcValue::TypeArray: return "a list";
    case XmlRpc::XmlRpcValue::TypeStruct: return "a dictionary";
    default: return "invalid";
  }
}

// A private parameter of type T, or `def` when it is not set. Set with
// another type it is an error naming the parameter and the type expected:
// `_rate:=fast` must stop the node, not run it at the default rate. Integers
// are taken where a number is expected (`rate: 20`), nothing else converts.
template <typename T>
T typedParam(const ros::NodeHandle& pnh, const std::string& name, const T& def) {
  XmlRpc::XmlRpcValue v;
  if (!pnh.getParam(name, v)) return def;
  const auto type = v.getType();
  const char* expected = nullptr;
  if constexpr (std::is_same_v<T, double>) {
    if (type == XmlRpc::XmlRpcValue::TypeDouble) return static_cast<double>(v);
    if (type == XmlRpc::XmlRpcValue::TypeInt) return static_cast<double>(static_cast<int>(v));
    expected = "a number";
  } else if constexpr (std::is_same_v<T, int>) {
    if (type == XmlRpc::XmlRpcValue::TypeInt) return static_cast<int>(v);
    expected = "an integer";
  } else if constexpr (std::is_same_v<T, bool>) {
    if (type == XmlRpc::XmlRpcValue::TypeBoolean) return static_cast<bool>(v);
    expected = "a boolean (true or false)";
  } else {
    static_assert(std::is_same_v<T, std::string>, "typedParam reads double, int, bool or std::string");
    if (type == XmlRpc::XmlRpcValue::TypeString) return static_cast<std::string>(v);
    expected = "a string";
  }
  std::string shown;
  if (type == XmlRpc::XmlRpcValue::TypeString) {
    shown = " '" + static_cast<std::string>(v) + "'";
  } else if (type == XmlRpc::XmlRpcValue::TypeDouble) {
    shown = " " + exact(static_cast<double>(v));
  } else if (type == XmlRpc::XmlRpcValue::TypeInt) {
    shown = " " + std::to_string(static_cast<int>(v));
  } else if (type == XmlRpc::XmlRpcValue::TypeBoolean) {
    shown = static_cast<bool>(v) ? " true" : " false";
  }
  throw Error("parameter ~" + name + " is " + xmlRpcTypeName(v) + shown + "; expected " + expected);
}

// Refuses a value (printed exactly) that breaks the rule.
void require(bool ok, const std::string& name, double value, const std::string& rule) {
  if (!ok) throw Error("parameter ~" + name + " must be " + rule + ", got " + exact(value));
}

double positiveSeconds(const ros::NodeHandle& pnh, const std::string& name, double def) {
  const double v = typedParam(pnh, name, def);
  require(v > 0 && std::isfinite(v), name, v, "a finite number of seconds > 0");
  return v;
}

int intParam(const ros::NodeHandle& pnh, const std::string& name, int def, int lo, int hi) {
  const int v = typedParam(pnh, name, def);
  if (v < lo || v > hi) {
    throw Error("parameter ~" + name + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                std::to_string(v));
  }
  return v;
}

void fill(const HealthReport& r, diagnostic_updater::DiagnosticStatusWrapper& d) {
  d.summary(static_cast<unsigned char>(r.level), r.message);
  for (const auto& kv : r.values) d.add(kv.first, kv.second);
}

}  // namespace

class XhandBridgeNode {
 public:
  XhandBridgeNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : updater_(nh, pnh) {
    // diagnostic_updater reads it itself and ignores a wrong type: check it here
    positiveSeconds(pnh, "diagnostic_period", 1.0);
    const std::string hand_name = typedParam<std::string>(pnh, "hand", "xhand");
    const std::string root = typedParam<std::string>(pnh, "package_root", defaultPackageRoot());
    rate_ = typedParam(pnh, "rate", 10.0);
    require(rate_ > 0 && std::isfinite(rate_), "rate", rate_, "a finite number of Hz > 0");
    max_temperature_ = typedParam(pnh, "max_temperature", 70.0);
    // A command goes on the wire when it arrives, not at the next poll (up to a period
    // later: 100 ms at 10 Hz, most of a 10 Hz loop's latency budget); at most one such
    // exchange per half period (or per reply timeout, if longer), the latest command winning.
    send_on_command_ = typedParam(pnh, "send_on_command", true);
    require(std::isfinite(max_temperature_), "max_temperature", max_temperature_, "finite (degC)");

    BridgeConfig cfg;
    const int hand_id = typedParam(pnh, "hand_id", 0);
    if (hand_id < 0 || hand_id > 255 || hand_id == kHostId) {
      throw Error("parameter ~hand_id must be 0..253, or 255 to accept any hand; got " + std::to_string(hand_id));
    }
    cfg.client.hand_id = static_cast<std::uint8_t>(hand_id);
    cfg.client.dead_after_timeouts = intParam(pnh, "dead_after_timeouts", 5, 1, 1000000);
    cfg.client.backoff_initial = positiveSeconds(pnh, "reconnect_backoff", 0.2);
    cfg.client.backoff_max = positiveSeconds(pnh, "reconnect_backoff_max", 5.0);
    require(cfg.client.backoff_max >= cfg.client.backoff_initial, "reconnect_backoff_max", cfg.client.backoff_max,
            ">= ~reconnect_backoff (" + exact(cfg.client.backoff_initial) + " s)");
    cfg.gains.kp = static_cast<std::int16_t>(intParam(pnh, "kp", 300, 0, 32767));
    cfg.gains.ki = static_cast<std::int16_t>(intParam(pnh, "ki", 0, 0, 32767));
    cfg.gains.kd = static_cast<std::int16_t>(intParam(pnh, "kd", 0, 0, 32767));
    cfg.gains.tor_max = static_cast<std::uint16_t>(intParam(pnh, "tor_max", 350, 0, 65535));
    const std::string mode = typedParam<std::string>(pnh, "mode", "position");
    if (mode == "position") {
      cfg.gains.mode = kModePosition;
    } else if (mode == "powerful") {
      cfg.gains.mode = kModePowerful;
    } else {
      throw Error("parameter ~mode is '" + mode + "' (expected position or powerful)");
    }
    cfg.watchdog_timeout = positiveSeconds(pnh, "watchdog_timeout", 0.5);
    cfg.hold_time = typedParam(pnh, "hold_time", 1.0);
    require(cfg.hold_time >= 0 && std::isfinite(cfg.hold_time), "hold_time", cfg.hold_time,
            "a finite number of seconds >= 0");
    cfg.position_margin = typedParam(pnh, "position_margin", 0.3);
    require(cfg.position_margin >= 0 && std::isfinite(cfg.position_margin), "position_margin", cfg.position_margin,
            "a finite number of radians >= 0");
    cfg.error_after_cycles = intParam(pnh, "error_after_cycles", 10, 1, 1000000);
    cfg.stale_after = positiveSeconds(pnh, "stale_after", std::max(1.0, 3.0 / rate_));

    const std::string transport = typedParam<std::string>(pnh, "transport", "serial");
    std::unique_ptr<Transport> link;
    if (transport == "serial") {
      SerialConfig s;
      s.device = typedParam<std::string>(pnh, "device", "/dev/ttyUSB0");
      s.baud = intParam(pnh, "baud", 3000000, 1, 100000000);
      s.rs485 = typedParam(pnh, "rs485", false);
      link = std::make_unique<SerialTransport>(s);
    } else if (transport == "can") {
      if (hand_id == kBroadcastId) throw Error("~transport can needs an explicit ~hand_id (its CAN ids derive from it)");
      const std::string iface = typedParam<std::string>(pnh, "can_interface", "can0");
      link = std::make_unique<CanTransport>(std::make_unique<SocketCanLink>(iface, kCanIdToHost + hand_id),
                                            kCanIdToHand + hand_id);
    } else {
      throw Error("parameter ~transport is '" + transport + "' (expected serial or can)");
    }
    // Unset, the reply timeout follows the rate; set, it is checked against it and the link.
    const double wire = minRoundTrip(*link);
    cfg.client.reply_timeout = typedParam(pnh, "reply_timeout", defaultReplyTimeout(rate_, wire));
    reply_timeout_ = cfg.client.reply_timeout;
    const std::string timing = checkTiming(rate_, cfg.client.reply_timeout, *link);
    if (!timing.empty()) throw Error("parameter " + timing);
    const std::string world_frame = typedParam<std::string>(pnh, "world_frame", "world");
    description_ = loadHand(hand_name, root);
    bridge_ = std::make_unique<XhandBridge>(description_, std::move(link), cfg);

    state_pub_ = nh.advertise<modex::HandState>("state", 10, true);
    joint_pub_ = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
    command_sub_ = nh.subscribe("command", 10, &XhandBridgeNode::onCommand, this);
    services_.push_back(nh.advertiseService("get_info", &XhandBridgeNode::onGetInfo, this));
    services_.push_back(nh.advertiseService("estop", &XhandBridgeNode::onEstop, this));

    publishHandFrame(world_frame);

    updater_.setHardwareID("xhand id " + std::to_string(hand_id) + " on " + bridge_->client().transport().describe());
    updater_.add("link", [this](diagnostic_updater::DiagnosticStatusWrapper& d) { fill(bridge_->linkReport(), d); });
    updater_.add("joints", [this](diagnostic_updater::DiagnosticStatusWrapper& d) {
      fill(bridge_->jointsReport(max_temperature_), d);
    });
    updater_.add("control",
                 [this](diagnostic_updater::DiagnosticStatusWrapper& d) { fill(bridge_->controlReport(), d); });
    ROS_INFO("xhand_bridge_node: %s, hand id %d, %s Hz, reply timeout %s s (the frames take at least %s s on the "
             "wire), watchdog %s s, commands sent %s",
             bridge_->client().transport().describe().c_str(), hand_id, exact(rate_).c_str(),
             exact(cfg.client.reply_timeout).c_str(), exact(wire).c_str(), exact(cfg.watchdog_timeout).c_str(),
             send_on_command_ ? "as they arrive" : "at the next poll");
  }

  void run() {
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / rate_));
    auto next = clock::now() + period;
    auto last_cycle = clock::now() - period;
    // the least time between two exchanges a command may start: a bus kept below its polling load
    const auto gap = std::max<clock::duration>(
        period / 2, std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(reply_timeout_)));
    bool was_connected = false;
    auto wait = [](clock::duration d) {
      ros::getGlobalCallbackQueue()->callAvailable(ros::WallDuration(std::chrono::duration<double>(d).count()));
    };
    while (ros::ok()) {
      bool on_command = false;
      for (auto now = clock::now(); now < next; now = clock::now()) {
        if (send_on_command_ && command_pending_) {
          const auto allowed = last_cycle + gap;
          if (now >= allowed) {
            on_command = true;
            break;
          }
          wait(std::min(next, allowed) - now);
        } else {
          wait(next - now);
        }
      }
      command_pending_ = false;
      last_cycle = clock::now();
      // polled on time, or a command sent early: then the next poll 1.5 periods on, so that a
      // planner commanding at the rate is never raced by a poll just before its command (which
      // would make the command wait out the gap); without commands the polls resume
      next = on_command ? last_cycle + period + period / 2 : next + period;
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
        ROS_WARN_THROTTLE(5.0, "xhand_bridge_node: no hand: %s", bridge_->lastFailure().c_str());
      } else if (!reading) {
        ROS_WARN_THROTTLE(5.0, "xhand_bridge_node: no accepted reading (%d cycles): %s", bridge_->failedCycles(),
                          bridge_->lastFailure().c_str());
      }
      if (reading) publish(*reading);
      updater_.update();
      if (clock::now() > next + 10 * period) next = clock::now() + period;  // fell far behind: don't burst
    }
  }

 private:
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
      return;
    }
    command_pending_ = true;
  }

  bool onGetInfo(modex::GetHandInfo::Request&, modex::GetHandInfo::Response& res) {
    // a control step of the real hand spans the sequential skip frames, as in simulation
    ros_bridge::fillHandInfo(description_, bridge_->model().joint_names,
                             1.0 / (rate_ * description_.skip_frames_sequential), &res);
    return true;
  }

  bool onEstop(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res) {
    const bool changed = req.data != bridge_->controller().estop();
    bridge_->setEstop(req.data);
    res.success = true;
    res.message = req.data ? "e-stop engaged: powerless until released and commanded again"
                           : "e-stop released: the hand stays powerless until the next command";
    if (!changed) {
      // repeated calls are answered the same, and logged once
    } else if (req.data) {
      ROS_WARN("xhand_bridge_node: %s", res.message.c_str());
    } else {
      ROS_INFO("xhand_bridge_node: %s", res.message.c_str());
    }
    return true;
  }

  HandDescription description_;
  std::unique_ptr<XhandBridge> bridge_;
  double rate_ = 10.0, max_temperature_ = 70.0;
  double reply_timeout_ = 0.05;
  bool send_on_command_ = true, command_pending_ = false;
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

// The XHAND bridge's logic, without ROS: command mapping and limits, the
// command watchdog and e-stop, reading validation, the link with its
// reconnect backoff, and fingertips by forward kinematics. xhand_bridge_node
// only moves parameters and messages in and out of XhandBridge.
#pragma once
#include <Eigen/Core>
#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"
#include "modex/core/urdf_kinematics.h"
#include "modex/xhand/protocol.h"
#include "modex/xhand/transport.h"

namespace modex::xhand {

// Seconds on a monotonic clock; tests inject their own.
using Clock = std::function<double()>;
Clock steadyClock();

using Joints = std::array<double, kJoints>;

struct JointLimit {
  double lower = 0, upper = 0;
};

// The hand's facts for the bridge: the YAML, the wire joint order checked
// against it, and the joint limits from the URDF.
struct XhandModel {
  HandDescription description;
  std::vector<std::string> joint_names;  // wire order
  std::vector<JointLimit> limits;        // per joint, radians
  static XhandModel load(const HandDescription& description);  // throws modex::Error naming the mismatch
};

// Normalised action a in [-1, 1] -> joint target lo + (a + 1) / 2 (hi - lo),
// the simulator's linear map, so a model learned in simulation commands the
// real hand the same way.
class CommandMapper {
 public:
  explicit CommandMapper(std::vector<JointLimit> limits) : limits_(std::move(limits)) {}
  // Refuses (with the reason naming the index) a wrong length, a non-finite
  // value or one outside [-1, 1]; nothing is clipped silently.
  bool map(const std::vector<double>& action, Joints* targets, std::string* why) const;
  Joints normalise(const Joints& positions) const;  // clipped to [-1, 1]
  double clampToLimits(int joint, double rad) const;
  const std::vector<JointLimit>& limits() const { return limits_; }

 private:
  std::vector<JointLimit> limits_;
};

enum class ControlState {
  kPowerless,  // no command yet, watchdog expired, or e-stop
  kActive,     // a fresh command is being tracked
  kHold,       // commands stopped: hold the position measured when they did
};
const char* controlStateName(ControlState state);

// No command within `timeout` -> hold; `hold_time` more -> powerless. Never
// commanded, or reset() -> powerless until the next command.
class Watchdog {
 public:
  Watchdog(double timeout, double hold_time);  // throws on a non-positive timeout or negative hold time
  void feed(double now) {
    last_ = now;
    fed_ = true;
  }
  void reset() { fed_ = false; }
  ControlState state(double now) const;
  double timeout() const { return timeout_; }

 private:
  double timeout_, hold_time_;
  double last_ = 0;
  bool fed_ = false;
};

struct Gains {
  std::int16_t kp = 300, ki = 0, kd = 0;
  std::uint16_t tor_max = 350;
  std::uint16_t mode = kModePosition;  // the mode of an active command: position or powerful
};

// Decides what goes on the wire each cycle.
class Controller {
 public:
  Controller(CommandMapper mapper, Gains gains, Watchdog watchdog, Clock clock);
  bool setAction(const std::vector<double>& action, std::string* why);  // counts refusals
  void setEstop(bool engaged);  // latches powerless; release waits for a fresh command
  bool estop() const { return estop_; }
  // The command for this cycle, given the latest valid measured position.
  HandCommand next(const std::optional<Joints>& measured);
  ControlState state() const { return state_; }
  std::uint64_t refused() const { return refused_; }
  const std::string& lastRefusal() const { return last_refusal_; }
  // The normalised action being held (the measured position, normalised, when not active).
  Joints heldAction(const std::optional<Joints>& measured) const;
  const Joints& targets() const { return targets_; }

 private:
  CommandMapper mapper_;
  Gains gains_;
  Watchdog watchdog_;
  Clock clock_;
  bool estop_ = false;
  bool have_action_ = false;
  Joints action_targets_{}, targets_{}, hold_targets_{};
  std::vector<double> action_;
  ControlState state_ = ControlState::kPowerless;
  std::uint64_t refused_ = 0;
  std::string last_refusal_;
};

// A reading fit to publish: finite, within the limits (plus a margin for
// sensor noise and calibration), not the zero-filled record a failed read
// leaves behind. Error words do not refuse a reading; they are reported.
bool validateReading(const HandState& state, const std::vector<JointLimit>& limits, double margin,
                     std::string* why);

struct ClientConfig {
  std::uint8_t hand_id = 0;       // 0xFF: broadcast, accept the first hand that answers
  int reply_timeout_ms = 50;      // the vendor's cycle: 20 ms commands, 50 ms reply timeout
  int dead_after_timeouts = 5;    // consecutive silent cycles (no byte at all) that count as the device gone
  double backoff_initial = 0.2;   // seconds before the first reconnect try
  double backoff_max = 5.0;
};

struct LinkStats {
  bool connected = false;  // the hand answered since the transport was last opened
  std::uint64_t sent = 0, replies = 0, timeouts = 0, wrong_id = 0, bad_payload = 0;
  std::uint64_t connects = 0, disconnects = 0, open_failures = 0;  // connects: opens that a hand answered
  int consecutive_timeouts = 0;
  double next_attempt = 0;  // clock time of the next reconnect try
  std::string last_error, version;
  int seen_id = -1;
  ParserStats parser;
};

// The request/reply link to one hand over any Transport, with reconnects.
class XhandClient {
 public:
  XhandClient(std::unique_ptr<Transport> transport, ClientConfig config, Clock clock);
  // Connects if due (backoff), sends the command, waits for the state reply.
  // nullopt on any failure, which is counted in stats().
  std::optional<HandState> exchange(const HandCommand& command);
  std::optional<std::string> queryVersion();
  const LinkStats& stats() const { return stats_; }
  const Transport& transport() const { return *transport_; }

 private:
  bool ensureOpen();
  void disconnect(const std::string& why);
  void drainInput();
  void answered();
  std::optional<Frame> awaitReply(std::uint8_t command);

  std::unique_ptr<Transport> transport_;
  ClientConfig config_;
  Clock clock_;
  FrameParser parser_;
  LinkStats stats_;
  double backoff_;
  bool fresh_open_ = false;
  std::vector<std::uint8_t> buf_;
};

struct BridgeConfig {
  ClientConfig client;
  Gains gains;
  double watchdog_timeout = 0.5;  // s without a command -> hold
  double hold_time = 1.0;         // s of hold -> powerless
  double position_margin = 0.3;   // rad beyond the limits a reading may stray
};

struct BridgeReading {
  HandState raw;
  Joints positions{};
  Eigen::VectorXd fingertips;  // 3 per fingertip, in the hand frame
  Joints action{};             // the normalised action held
  bool error_words = false;
};

class XhandBridge {
 public:
  XhandBridge(const HandDescription& description, std::unique_ptr<Transport> transport, BridgeConfig config,
              Clock clock = steadyClock());
  bool command(const std::vector<double>& action, std::string* why) { return controller_.setAction(action, why); }
  void setEstop(bool engaged) { controller_.setEstop(engaged); }
  // One control period: command out, state in. nullopt when no valid reading came.
  std::optional<BridgeReading> cycle();

  const XhandModel& model() const { return model_; }
  const Controller& controller() const { return controller_; }
  const XhandClient& client() const { return client_; }
  std::uint64_t rejectedReadings() const { return rejected_readings_; }
  const std::string& lastRejection() const { return last_rejection_; }
  const std::optional<HandState>& lastState() const { return last_raw_; }
  Eigen::VectorXd fingertips(const Joints& q) const;

 private:
  XhandModel model_;
  BridgeConfig config_;
  Controller controller_;
  XhandClient client_;
  UrdfKinematics kinematics_;
  std::optional<Joints> measured_;
  std::optional<HandState> last_raw_;
  std::uint64_t rejected_readings_ = 0;
  std::string last_rejection_;
};

}  // namespace modex::xhand

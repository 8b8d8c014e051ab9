#include "modex/xhand/bridge.h"

#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "modex/core/error.h"

namespace modex::xhand {

Clock steadyClock() {
  return [] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  };
}

// ------------------------------------------------------------ model

XhandModel XhandModel::load(const HandDescription& d) {
  XhandModel m;
  m.description = d;
  if (static_cast<int>(d.actuators.size()) != kJoints) {
    throw Error("hand '" + d.name + "' (" + d.yaml_path + ") has " + std::to_string(d.actuators.size()) +
                " actuators; the XHAND protocol carries " + std::to_string(kJoints) + " joints");
  }
  for (int j = 0; j < kJoints; ++j) {
    const std::string expected = std::string("a_") + kJointNames[j];
    if (d.actuators[j] != expected) {
      throw Error("hand '" + d.name + "' actuator " + std::to_string(j) + " is '" + d.actuators[j] +
                  "', the XHAND wire order needs '" + expected + "' (" + d.yaml_path + ")");
    }
    m.joint_names.emplace_back(kJointNames[j]);
  }
  const urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDFFile(d.urdf_path);
  if (!urdf) throw Error("cannot parse URDF " + d.urdf_path);
  for (const auto& name : m.joint_names) {
    const auto joint = urdf->getJoint(name);
    if (!joint || !joint->limits) throw Error("URDF " + d.urdf_path + " has no limited joint '" + name + "'");
    if (!(joint->limits->lower < joint->limits->upper)) {
      throw Error("URDF " + d.urdf_path + " joint '" + name + "' has an empty range");
    }
    m.limits.push_back({joint->limits->lower, joint->limits->upper});
  }
  return m;
}

// ------------------------------------------------------------ mapping

bool CommandMapper::map(const std::vector<double>& action, Joints* targets, std::string* why) const {
  auto refuse = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (action.size() != static_cast<size_t>(kJoints)) {
    return refuse("action has " + std::to_string(action.size()) + " values, the XHAND expects " +
                  std::to_string(kJoints));
  }
  constexpr double kTolerance = 1e-9;  // float noise at the bounds is not an error
  for (int j = 0; j < kJoints; ++j) {
    const double a = action[j];
    if (!std::isfinite(a)) return refuse("action[" + std::to_string(j) + "] (" + kJointNames[j] + ") is not finite");
    if (a < -1.0 - kTolerance || a > 1.0 + kTolerance) {
      return refuse("action[" + std::to_string(j) + "] (" + kJointNames[j] + ") is " + std::to_string(a) +
                    ", outside [-1, 1]");
    }
  }
  for (int j = 0; j < kJoints; ++j) {
    const double a = std::clamp(action[j], -1.0, 1.0);
    (*targets)[j] = clampToLimits(j, limits_[j].lower + 0.5 * (a + 1.0) * (limits_[j].upper - limits_[j].lower));
  }
  return true;
}

Joints CommandMapper::normalise(const Joints& q) const {
  Joints a{};
  for (int j = 0; j < kJoints; ++j) {
    a[j] = std::clamp(2.0 * (q[j] - limits_[j].lower) / (limits_[j].upper - limits_[j].lower) - 1.0, -1.0, 1.0);
  }
  return a;
}

double CommandMapper::clampToLimits(int j, double rad) const {
  return std::clamp(rad, limits_[j].lower, limits_[j].upper);
}

// ------------------------------------------------------------ watchdog

const char* controlStateName(ControlState s) {
  switch (s) {
    case ControlState::kPowerless: return "powerless";
    case ControlState::kActive: return "active";
    case ControlState::kHold: return "hold";
  }
  return "?";
}

Watchdog::Watchdog(double timeout, double hold_time) : timeout_(timeout), hold_time_(hold_time) {
  if (!(timeout > 0)) throw Error("watchdog timeout must be > 0 s, got " + std::to_string(timeout));
  if (!(hold_time >= 0)) throw Error("watchdog hold time must be >= 0 s, got " + std::to_string(hold_time));
}

ControlState Watchdog::state(double now) const {
  if (!fed_) return ControlState::kPowerless;
  const double since = now - last_;
  if (since <= timeout_) return ControlState::kActive;
  if (since <= timeout_ + hold_time_) return ControlState::kHold;
  return ControlState::kPowerless;
}

// ------------------------------------------------------------ controller

Controller::Controller(CommandMapper mapper, Gains gains, Watchdog watchdog, Clock clock)
    : mapper_(std::move(mapper)), gains_(gains), watchdog_(watchdog), clock_(std::move(clock)) {
  if (gains_.mode != kModePosition && gains_.mode != kModePowerful) {
    throw Error("active mode must be 3 (position) or 5 (powerful), got " + std::to_string(gains_.mode));
  }
}

bool Controller::setAction(const std::vector<double>& action, std::string* why) {
  Joints t;
  std::string reason;
  if (!mapper_.map(action, &t, &reason)) {
    ++refused_;
    last_refusal_ = reason;
    if (why) *why = reason;
    return false;
  }
  action_targets_ = t;
  action_ = action;
  have_action_ = true;
  watchdog_.feed(clock_());
  return true;
}

void Controller::setEstop(bool engaged) {
  estop_ = engaged;
  // Whether engaged or released, only a command sent after this may move the hand.
  watchdog_.reset();
  have_action_ = false;
}

HandCommand Controller::next(const std::optional<Joints>& measured) {
  ControlState s = estop_ ? ControlState::kPowerless : watchdog_.state(clock_());
  if (s == ControlState::kActive && !have_action_) s = ControlState::kPowerless;
  if (s == ControlState::kHold && state_ != ControlState::kHold) {
    // latch where the hand is now; without a reading, there is nothing safe to hold
    if (measured) {
      for (int j = 0; j < kJoints; ++j) hold_targets_[j] = mapper_.clampToLimits(j, (*measured)[j]);
    } else {
      s = ControlState::kPowerless;
    }
  }
  state_ = s;
  HandCommand c;
  for (int j = 0; j < kJoints; ++j) {
    JointCommand& jc = c.joints[j];
    jc.kp = gains_.kp;
    jc.ki = gains_.ki;
    jc.kd = gains_.kd;
    jc.tor_max = gains_.tor_max;
    double target = measured ? mapper_.clampToLimits(j, (*measured)[j]) : 0.0;
    std::uint16_t mode = kModePowerless;
    if (s == ControlState::kActive) {
      target = action_targets_[j];
      mode = gains_.mode;
    } else if (s == ControlState::kHold) {
      target = hold_targets_[j];
      mode = kModePosition;
    }
    if (!std::isfinite(target)) {  // cannot happen by construction; never let it reach an actuator
      target = 0.0;
      mode = kModePowerless;
    }
    jc.position = static_cast<float>(mapper_.clampToLimits(j, target));
    jc.mode = mode;
    targets_[j] = jc.position;
  }
  return c;
}

Joints Controller::heldAction(const std::optional<Joints>& measured) const {
  if (state_ == ControlState::kActive) {
    Joints a{};
    std::copy(action_.begin(), action_.end(), a.begin());
    return a;
  }
  if (state_ == ControlState::kHold) return mapper_.normalise(hold_targets_);
  return measured ? mapper_.normalise(*measured) : Joints{};
}

// ------------------------------------------------------------ validation

bool validateReading(const HandState& s, const std::vector<JointLimit>& limits, double margin, std::string* why) {
  auto refuse = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  bool all_zero = true;
  for (int j = 0; j < kJoints; ++j) {
    const JointState& js = s.joints[j];
    if (js.position != 0.0f || js.torque != 0 || js.raw_position != 0 || js.temperature != 0) all_zero = false;
  }
  if (all_zero) return refuse("zero-filled reading (every joint's position, torque, raw position and temperature is 0)");
  for (int j = 0; j < kJoints; ++j) {
    const double q = s.joints[j].position;
    if (!std::isfinite(q)) return refuse(std::string("joint ") + kJointNames[j] + " position is not finite");
    if (q < limits[j].lower - margin || q > limits[j].upper + margin) {
      return refuse(std::string("joint ") + kJointNames[j] + " position " + std::to_string(q) + " rad is outside [" +
                    std::to_string(limits[j].lower) + ", " + std::to_string(limits[j].upper) + "] by more than " +
                    std::to_string(margin));
    }
  }
  return true;
}

// ------------------------------------------------------------ client

XhandClient::XhandClient(std::unique_ptr<Transport> transport, ClientConfig config, Clock clock)
    : transport_(std::move(transport)), config_(config), clock_(std::move(clock)), backoff_(config.backoff_initial),
      buf_(4096) {
  if (config_.hand_id == kHostId) throw Error("hand id 0xFE is the host's own id");
  if (config_.reply_timeout_ms < 1) throw Error("reply timeout must be >= 1 ms");
}

bool XhandClient::ensureOpen() {
  if (transport_->isOpen()) return true;
  const double now = clock_();
  if (now < stats_.next_attempt) return false;
  try {
    transport_->open();
  } catch (const TransportError& e) {
    ++stats_.open_failures;
    stats_.last_error = e.what();
    stats_.next_attempt = now + backoff_;
    backoff_ = std::min(config_.backoff_max, 2.0 * backoff_);
    return false;
  }
  parser_.reset();
  stats_.consecutive_timeouts = 0;
  fresh_open_ = true;
  // The version doubles as a check that a hand answers at this id; if none
  // does, the real-time exchange that follows counts the silence.
  if (auto v = queryVersion()) stats_.version = *v;
  return transport_->isOpen();
}

void XhandClient::answered() {
  stats_.consecutive_timeouts = 0;
  ++stats_.replies;
  stats_.connected = true;
  backoff_ = config_.backoff_initial;  // only a hand that answers resets the backoff
  if (fresh_open_) ++stats_.connects;
  fresh_open_ = false;
}

void XhandClient::disconnect(const std::string& why) {
  transport_->close();
  if (stats_.connected) ++stats_.disconnects;
  stats_.connected = false;
  stats_.last_error = why;
  stats_.next_attempt = clock_() + backoff_;
  backoff_ = std::min(config_.backoff_max, 2.0 * backoff_);
  parser_.reset();
}

void XhandClient::drainInput() {
  // Late replies of an earlier cycle must not pass for this cycle's reply.
  std::vector<Frame> stale;
  for (int i = 0; i < 64; ++i) {
    const std::size_t n = transport_->read(buf_.data(), buf_.size(), 0);
    if (n == 0) break;
    parser_.feed(buf_.data(), n, &stale);
  }
  parser_.expire();
  stats_.parser = parser_.stats();
}

std::optional<Frame> XhandClient::awaitReply(std::uint8_t command) {
  const double deadline = clock_() + config_.reply_timeout_ms / 1000.0;
  std::vector<Frame> frames;
  bool heard = false;
  for (;;) {
    const int left = static_cast<int>(std::ceil((deadline - clock_()) * 1000.0));
    if (left <= 0) break;
    const std::size_t n = transport_->read(buf_.data(), buf_.size(), left);
    if (n == 0) continue;
    heard = true;
    parser_.feed(buf_.data(), n, &frames);
    stats_.parser = parser_.stats();
    for (auto& f : frames) {
      if (f.dest != kHostId || f.command != command) continue;
      if (config_.hand_id != kBroadcastId && f.source != config_.hand_id) {
        ++stats_.wrong_id;
        stats_.seen_id = f.source;
        continue;
      }
      stats_.seen_id = f.source;
      return std::move(f);
    }
    frames.clear();
  }
  parser_.expire();
  stats_.parser = parser_.stats();
  ++stats_.timeouts;
  // Only silence suggests the hand is gone; a garbled reply proves it is there.
  stats_.consecutive_timeouts = heard ? 0 : stats_.consecutive_timeouts + 1;
  return std::nullopt;
}

std::optional<std::string> XhandClient::queryVersion() {
  try {
    drainInput();
    const auto bytes = encodeFrame(versionRequest(config_.hand_id));
    transport_->write(bytes.data(), bytes.size());
    ++stats_.sent;
    auto f = awaitReply(kCmdVersion);
    if (!f) return std::nullopt;
    answered();
    std::string v(f->payload.begin(), f->payload.end());
    for (char& c : v) {
      if (c < 0x20 || c > 0x7E) c = '?';
    }
    return v;
  } catch (const TransportError& e) {
    disconnect(e.what());
    return std::nullopt;
  }
}

std::optional<HandState> XhandClient::exchange(const HandCommand& command) {
  if (!ensureOpen()) return std::nullopt;
  try {
    drainInput();
    const auto bytes = encodeFrame(commandFrame(config_.hand_id, command));
    transport_->write(bytes.data(), bytes.size());
    ++stats_.sent;
    auto f = awaitReply(kCmdRealtime);
    if (!f) {
      if (stats_.consecutive_timeouts >= config_.dead_after_timeouts) {
        disconnect("no reply from hand " + std::to_string(config_.hand_id) + " in " +
                   std::to_string(stats_.consecutive_timeouts) + " consecutive cycles on " + transport_->describe());
      }
      return std::nullopt;
    }
    answered();
    try {
      return decodeState(f->payload);
    } catch (const Error& e) {
      ++stats_.bad_payload;
      stats_.last_error = e.what();
      return std::nullopt;
    }
  } catch (const TransportError& e) {
    disconnect(e.what());
    return std::nullopt;
  }
}

// ------------------------------------------------------------ bridge

XhandBridge::XhandBridge(const HandDescription& description, std::unique_ptr<Transport> transport,
                         BridgeConfig config, Clock clock)
    : model_(XhandModel::load(description)),
      config_(config),
      controller_(CommandMapper(model_.limits), config.gains, Watchdog(config.watchdog_timeout, config.hold_time),
                  clock),
      client_(std::move(transport), config.client, clock),
      kinematics_(description.urdf_path) {
  if (!(config.position_margin >= 0)) throw Error("position margin must be >= 0 rad");
  for (const auto& tip : description.fingertips) {
    kinematics_.linkPose(tip, description.hand_frame, {});  // throws now, naming a missing link, not in the loop
  }
}

Eigen::VectorXd XhandBridge::fingertips(const Joints& q) const {
  std::map<std::string, double> joints;
  for (int j = 0; j < kJoints; ++j) joints[model_.joint_names[j]] = q[j];
  const auto& tips = model_.description.fingertips;
  Eigen::VectorXd out(3 * tips.size());
  for (size_t k = 0; k < tips.size(); ++k) {
    out.segment<3>(3 * k) = kinematics_.linkPose(tips[k], model_.description.hand_frame, joints).translation();
  }
  return out;
}

std::optional<BridgeReading> XhandBridge::cycle() {
  const HandCommand cmd = controller_.next(measured_);
  const auto state = client_.exchange(cmd);
  if (!client_.stats().connected) measured_.reset();  // a reconnected hand may have moved
  if (!state) return std::nullopt;
  last_raw_ = *state;
  std::string why;
  if (!validateReading(*state, model_.limits, config_.position_margin, &why)) {
    ++rejected_readings_;
    last_rejection_ = why;
    return std::nullopt;
  }
  BridgeReading r;
  r.raw = *state;
  for (int j = 0; j < kJoints; ++j) {
    r.positions[j] = state->joints[j].position;
    const auto& js = state->joints[j];
    r.error_words = r.error_words || js.error_comm || js.error_joint || js.error_tip;
  }
  measured_ = r.positions;
  r.fingertips = fingertips(r.positions);
  r.action = controller_.heldAction(measured_);
  return r;
}

}  // namespace modex::xhand

#include "modex/xhand/emulator.h"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "modex/core/error.h"

namespace modex::xhand {

Emulator::Emulator(const HandDescription& description, std::uint8_t hand_id, std::uint64_t seed)
    : hand_(description), hand_id_(hand_id), rng_(seed), last_step_(std::chrono::steady_clock::now()) {
  if (hand_id == kHostId || hand_id == kBroadcastId) {
    throw Error("emulated hand id must be 0..253, got " + std::to_string(hand_id));
  }
  if (hand_.actionDim() != kJoints) {
    throw Error("hand '" + description.name + "' has " + std::to_string(hand_.actionDim()) +
                " actuators; the XHAND emulator needs " + std::to_string(kJoints));
  }
  for (int j = 0; j < kJoints; ++j) {
    if (hand_.model().jointNames()[j] != kJointNames[j]) {
      throw Error("model joint " + std::to_string(j) + " of '" + description.name + "' is '" +
                  hand_.model().jointNames()[j] + "', the XHAND wire order needs '" + kJointNames[j] + "'");
    }
  }
  hand_.reset(seed);
  const mjModel* m = hand_.model().mj();
  for (int id : hand_.model().actuatorIds()) {
    lo_.push_back(m->actuator_ctrlrange[2 * id]);
    hi_.push_back(m->actuator_ctrlrange[2 * id + 1]);
  }
}

void Emulator::setFaults(const EmulatorFaults& f) {
  std::lock_guard<std::mutex> lock(mutex_);
  faults_ = f;
}

EmulatorFaults Emulator::faults() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return faults_;
}

EmulatorStats Emulator::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  EmulatorStats s = stats_;
  s.parser = parser_.stats();
  return s;
}

std::vector<double> Emulator::jointPositions() const {
  std::lock_guard<std::mutex> lock(mutex_);
  const HandSnapshot s = hand_.snapshot();
  return std::vector<double>(s.joint_positions.data(), s.joint_positions.data() + s.joint_positions.size());
}

bool Emulator::objectPose(Eigen::Isometry3d* T) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const mjModel* m = hand_.model().mj();
  const int b = mj_name2id(m, mjOBJ_BODY, "object");
  if (b < 0) return false;
  const mjData* d = hand_.mjdata();
  T->setIdentity();
  T->translation() = Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * b);
  T->linear() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->xmat + 9 * b);
  return true;
}

// The simulated hand lives in wall time: each request advances it by the time
// since the last one (capped, so a long pause does not cost a long catch-up).
void Emulator::advancePhysics() {
  const auto now = std::chrono::steady_clock::now();
  const double dt = std::min(0.25, std::chrono::duration<double>(now - last_step_).count());
  last_step_ = now;
  const int frames = static_cast<int>(dt / hand_.model().timestep());
  mjData* d = hand_.mjdata();
  const mjModel* m = hand_.model().mj();
  const auto& ids = hand_.model().actuatorIds();
  const auto& qadr = hand_.model().jointQposAddresses();
  for (int f = 0; f < frames; f += 5) {
    if (mode_ == kModePowerless) {
      // A powerless servo exerts no torque: the position actuator's target
      // follows the joint, so only damping and gravity act.
      for (int j = 0; j < kJoints; ++j) {
        d->ctrl[ids[j]] = std::clamp(d->qpos[qadr[j]], m->actuator_ctrlrange[2 * ids[j]],
                                     m->actuator_ctrlrange[2 * ids[j] + 1]);
      }
    }
    hand_.stepFrames(std::min(5, frames - f));
  }
}

HandState Emulator::measure() const {
  HandState s;
  const HandSnapshot snap = hand_.snapshot();
  const mjData* d = hand_.mjdata();
  const auto& ids = hand_.model().actuatorIds();
  for (int j = 0; j < kJoints; ++j) {
    JointState& js = s.joints[j];
    const double q = snap.joint_positions[j];
    js.torque = static_cast<std::int16_t>(std::clamp(d->actuator_force[ids[j]] * 1000.0, -32768.0, 32767.0));
    js.raw_position = static_cast<std::uint16_t>(std::clamp((q + M_PI) / (2 * M_PI), 0.0, 1.0) * 65535.0);
    js.temperature = static_cast<std::int16_t>(std::lround(faults_.temperature));
    js.error_joint = faults_.error_joint;
    js.position = static_cast<float>(q + faults_.position_offset);
    if (j == faults_.nan_joint) js.position = std::numeric_limits<float>::quiet_NaN();
  }
  for (auto& tip : s.tips) {
    tip.temperatures.fill(30);
    tip.temperature = 30;
  }
  return s;
}

std::vector<std::uint8_t> Emulator::handle(const Frame& f) {
  if (f.source != kHostId || (f.dest != hand_id_ && f.dest != kBroadcastId)) return {};  // not for us
  Frame reply;
  reply.source = faults_.answer_as >= 0 ? static_cast<std::uint8_t>(faults_.answer_as) : hand_id_;
  reply.dest = kHostId;
  reply.command = f.command;
  if (f.command == kCmdVersion) {
    ++stats_.versions;
    reply.payload.assign(kVersion, kVersion + std::strlen(kVersion));
  } else if (f.command == kCmdRealtime) {
    HandCommand c;
    try {
      c = decodeCommand(f.payload);
    } catch (const Error&) {
      return {};  // a real hand ignores what it cannot read
    }
    advancePhysics();
    ++stats_.commands;
    // One mode for the hand: powerless if any joint is (the bridge sends one mode).
    mode_ = kModePosition;
    Eigen::VectorXd action(kJoints);
    for (int j = 0; j < kJoints; ++j) {
      const JointCommand& jc = c.joints[j];
      constexpr double kFloatRounding = 1e-6;
      if (!std::isfinite(jc.position) || jc.position < lo_[j] - kFloatRounding ||
          jc.position > hi_[j] + kFloatRounding) {
        ++stats_.bad_targets;
      }
      if (jc.mode == kModePowerless || !std::isfinite(jc.position)) mode_ = kModePowerless;
      const double target = std::isfinite(jc.position) ? std::clamp<double>(jc.position, lo_[j], hi_[j]) : lo_[j];
      action[j] = 2.0 * (target - lo_[j]) / (hi_[j] - lo_[j]) - 1.0;
    }
    stats_.last_mode = mode_;
    if (mode_ != kModePowerless) hand_.setAction(action);
    reply.payload =
        faults_.zero_state ? std::vector<std::uint8_t>(layout::kStatePayload, 0) : encodeState(measure());
  } else {
    return {};
  }
  ++stats_.replies;
  return applyFaults(encodeFrame(reply));
}

std::vector<std::uint8_t> Emulator::applyFaults(std::vector<std::uint8_t> bytes) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto chance = [&](double p) { return p > 0 && u(rng_) < p; };
  if (faults_.mute) return {};
  if (chance(faults_.drop)) {
    ++stats_.faults_applied;
    return {};
  }
  if (chance(faults_.corrupt) && bytes.size() > layout::kOverhead) {
    ++stats_.faults_applied;
    std::uniform_int_distribution<std::size_t> at(layout::kHeaderSize, bytes.size() - layout::kCrcSize - 1);
    std::uniform_int_distribution<int> bit(0, 7);
    bytes[at(rng_)] ^= static_cast<std::uint8_t>(1u << bit(rng_));
  }
  if (chance(faults_.truncate)) {
    ++stats_.faults_applied;
    std::uniform_int_distribution<std::size_t> keep(1, bytes.size() - 1);
    bytes.resize(keep(rng_));
  }
  if (chance(faults_.garbage)) {
    ++stats_.faults_applied;
    std::uniform_int_distribution<int> len(1, 64), byte(0, 255);
    std::vector<std::uint8_t> g(static_cast<std::size_t>(len(rng_)));
    for (auto& b : g) b = static_cast<std::uint8_t>(byte(rng_));
    bytes.insert(bytes.begin(), g.begin(), g.end());
  }
  return bytes;
}

std::vector<std::uint8_t> Emulator::receive(const std::uint8_t* data, std::size_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Frame> frames;
  parser_.feed(data, n, &frames);
  std::vector<std::uint8_t> out;
  for (const Frame& f : frames) {
    const auto r = handle(f);
    out.insert(out.end(), r.begin(), r.end());
  }
  return out;
}

bool Emulator::serve(Transport& device, int timeout_ms) {
  if (!device.isOpen()) return false;
  std::uint8_t buf[4096];
  const std::size_t n = device.read(buf, sizeof buf, std::chrono::milliseconds(timeout_ms));
  if (n == 0) return true;
  const auto reply = receive(buf, n);
  if (reply.empty()) return true;
  const int delay = faults().delay_ms;
  if (delay > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay));
  device.write(reply.data(), reply.size());
  return true;
}

// ------------------------------------------------------------ pty

void PtyDevice::open() {
  if (master_ >= 0) return;
  termios raw{};
  cfmakeraw(&raw);  // the slave is a raw line from the first byte
  char name[256] = {0};
  if (openpty(&master_, &slave_, name, &raw, nullptr) != 0) {
    master_ = slave_ = -1;
    throw TransportError(std::string("openpty failed: ") + std::strerror(errno));
  }
  fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
  fcntl(master_, F_SETFD, FD_CLOEXEC);
  fcntl(slave_, F_SETFD, FD_CLOEXEC);
  slave_path_ = name;
  if (!link_.empty()) {
    ::unlink(link_.c_str());
    if (::symlink(slave_path_.c_str(), link_.c_str()) != 0) {
      const int e = errno;
      close();
      throw TransportError("cannot create the pty link " + link_ + ": " + std::strerror(e));
    }
  }
}

void PtyDevice::close() {
  if (!link_.empty() && master_ >= 0) ::unlink(link_.c_str());
  if (slave_ >= 0) ::close(slave_);  // held open so the master never sees EIO between host connections
  if (master_ >= 0) ::close(master_);
  master_ = slave_ = -1;
}

void PtyDevice::write(const std::uint8_t* data, std::size_t n) {
  if (master_ < 0) throw TransportError("pty is closed");
  std::size_t done = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
  while (done < n) {
    const ssize_t w = ::write(master_, data + done, n - done);
    if (w > 0) {
      done += static_cast<std::size_t>(w);
      continue;
    }
    if (w < 0 && errno != EAGAIN && errno != EINTR) throw TransportError(std::string("pty write: ") + std::strerror(errno));
    // nobody reads the slave: like a wire, the rest is lost
    if (std::chrono::steady_clock::now() > deadline) return;
    pollfd p{master_, POLLOUT, 0};
    ::poll(&p, 1, 5);
  }
}

std::size_t PtyDevice::read(std::uint8_t* buf, std::size_t cap, std::chrono::microseconds timeout) {
  if (master_ < 0) throw TransportError("pty is closed");
  pollfd p{master_, POLLIN, 0};
  const long long us = std::max<long long>(0, timeout.count());
  const timespec ts{static_cast<time_t>(us / 1000000), static_cast<long>(us % 1000000) * 1000};
  if (::ppoll(&p, 1, &ts, nullptr) <= 0 || !(p.revents & POLLIN)) return 0;
  const ssize_t n = ::read(master_, buf, cap);
  return n > 0 ? static_cast<std::size_t>(n) : 0;
}

}  // namespace modex::xhand

// An XHAND1 emulator: speaks the protocol (protocol.h) as the hand would,
// backed by modex::SimHand on the MuJoCo xhand model, with fault injection.
// It serves any device-side Transport: a pseudo-terminal (PtyDevice: the
// bridge opens its slave as it would /dev/ttyUSB0) or a CanTransport on the
// in-process CAN bus.
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <Eigen/Geometry>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "modex/core/sim_hand.h"
#include "modex/xhand/protocol.h"
#include "modex/xhand/transport.h"

namespace modex::xhand {

struct EmulatorFaults {
  double corrupt = 0;   // probability a reply has one payload byte flipped (a CRC error)
  double drop = 0;      // probability a reply is not sent
  double truncate = 0;  // probability a reply is cut short
  double garbage = 0;   // probability 1..64 random bytes precede a reply
  int delay_ms = 0;     // added before every reply
  bool mute = false;    // stop answering (a hand that hangs, link still up)
  std::uint16_t error_joint = 0;  // error word reported by every joint board
  int answer_as = -1;   // 0..254: reply with this id instead of the hand's
  double temperature = 35.0;      // degC reported by every joint
  // Readings that arrive intact (CRC-valid) but must not be believed:
  bool zero_state = false;      // every state reply's payload all zeros (a failed read on the hand)
  int nan_joint = -1;           // 0..11: that joint reports a NaN position
  double position_offset = 0;   // rad added to every reported position (a miscalibrated or broken encoder)
};

struct EmulatorStats {
  std::uint64_t commands = 0, versions = 0, replies = 0, faults_applied = 0;
  // Joint targets received that were not finite, or outside the joints'
  // ranges (by more than float rounding): what a bridge must never send.
  std::uint64_t bad_targets = 0;
  std::uint16_t last_mode = kModePowerless;
  ParserStats parser;
};

class Emulator {
 public:
  static constexpr const char* kVersion = "modex-xhand-emulator 1.0";

  Emulator(const HandDescription& description, std::uint8_t hand_id, std::uint64_t seed = 1);

  // The protocol core: bytes from the host in, bytes to the host out (faults
  // applied, except the delay, which serve() applies).
  std::vector<std::uint8_t> receive(const std::uint8_t* data, std::size_t n);

  // One pass on a device-side transport: waits up to timeout_ms for bytes and
  // answers them. Returns false when the transport is not open.
  bool serve(Transport& device, int timeout_ms);

  void setFaults(const EmulatorFaults& faults);
  EmulatorFaults faults() const;
  EmulatorStats stats() const;
  std::vector<double> jointPositions() const;  // wire order, radians
  // The simulated world's ground truth, not on the wire: the pose (world frame)
  // of the body "object" when the hand's model is an object scene
  // (models/xhand/scene_*.xml). False, nothing written, when it has none.
  bool objectPose(Eigen::Isometry3d* world_T_object) const;
  std::uint8_t handId() const { return hand_id_; }

 private:
  std::vector<std::uint8_t> handle(const Frame& frame);
  void advancePhysics();
  HandState measure() const;
  std::vector<std::uint8_t> applyFaults(std::vector<std::uint8_t> reply);

  mutable std::mutex mutex_;
  SimHand hand_;
  std::uint8_t hand_id_;
  FrameParser parser_;
  EmulatorFaults faults_;
  EmulatorStats stats_;
  std::mt19937_64 rng_;
  std::uint16_t mode_ = kModePowerless;
  std::chrono::steady_clock::time_point last_step_;
  std::vector<double> lo_, hi_;
};

// The device side of a pseudo-terminal. open() creates a pty (raw) and points
// `link` (if not empty) at its slave; close() is unplugging the cable: the
// slave hangs up and the link disappears. Opening again is a replug, on a new
// /dev/pts/N behind the same link.
class PtyDevice : public Transport {
 public:
  explicit PtyDevice(std::string link = "") : link_(std::move(link)) {}
  ~PtyDevice() override { close(); }
  void open() override;
  void close() override;
  bool isOpen() const override { return master_ >= 0; }
  void write(const std::uint8_t* data, std::size_t n) override;
  std::size_t read(std::uint8_t* buf, std::size_t cap, std::chrono::microseconds timeout) override;
  std::string describe() const override { return "pty " + slave_path_; }
  const std::string& slavePath() const { return slave_path_; }
  const std::string& link() const { return link_; }

 private:
  std::string link_, slave_path_;
  int master_ = -1, slave_ = -1;
};

}  // namespace modex::xhand

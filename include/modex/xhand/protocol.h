// The XHAND1 wire protocol: frame codec, payload layouts and an incremental
// stream parser. No ROS, no I/O.
//
// ONE PLACE FOR THE BYTE LAYOUT. No frame-level manual of the XHAND1 is
// public; what is known (vendor SDK headers, a vendor-derived driver, a third
// party forwarding the RS485 stream) is collected in
// ../shared/reference/xhand.md. Every offset and width below is named in the
// `layout` namespace and used nowhere else, so a correction against the vendor
// manual is an edit of this header (and of docs/xhand.md, which mirrors it).
//
// Frame (all multi-byte fields little-endian):
//
//   offset size field
//   0      1    0x55                       header, byte 0
//   1      1    0xAA                       header, byte 1
//   2      1    source id                  host 0xFE; a hand sends its own id
//   3      1    destination id             hand id, 0xFF broadcast; 0xFE for the host
//   4      1    command                    0x02 real-time command/state, 0x13 version
//   5      2    payload length N           uint16
//   7      N    payload
//   7+N    2    CRC16                      uint16, over bytes [0, 7+N)
//
// CRC: polynomial 0x1021 (the "CCITT table" of xhand.md), MSB first, no
// reflection, no final xor, init 0xFFFF, i.e. CRC-16/CCITT-FALSE
// ("123456789" -> 0x29B1), over the whole frame from the 0x55 header byte to
// the last payload byte, sent low byte first. ASSUMPTIONS to check against the
// manual: the init value (0x0000 would be CRC-16/XMODEM, "123456789" ->
// 0x31C3: change kCrcInit), the byte range covered and the CRC byte order.
//
// Real-time command payload (host -> hand, command 0x02): 12 joint records of
// 20 bytes, in the wire joint order of kJointNames, 240 bytes:
//
//   offset size type    field
//   0      2    int16   joint id (0..11)
//   2      2    int16   kp                 typical 100..500
//   4      2    int16   ki
//   6      2    int16   kd
//   8      4    float32 position target, radians
//   12     2    uint16  tor_max            typical 300..400
//   14     2    uint16  mode               0 powerless, 3 position, 5 powerful
//   16     4    -       reserved (two words, sent as 0)
//
// Real-time state payload (hand -> host, reply to 0x02), 2,208 bytes (the
// size of the reply in the field capture): 12 joint records of 24 bytes, then
// 5 fingertip records of 384 bytes. The record widths are chosen so that the
// total is the captured 2,208; the order of fields follows the vendor SDK's
// struct, their widths are assumptions.
//
//   joint record, 24 bytes           fingertip record, 384 bytes
//   0  4 float32 position, rad       0   1   int8   fx (summed force)
//   4  2 int16   torque              1   1   int8   fy
//   6  2 uint16  raw_position        2   1   uint8  fz
//   8  2 int16   temperature, degC   3   360 taxels: 120 x (int8 x, int8 y, uint8 z)
//   10 2 uint16  error, comm. board  363 20  uint8  temperatures, degC
//   12 2 uint16  error, joint board  383 1   uint8  combined temperature, degC
//   14 2 uint16  error, tip board
//   16 8 -       reserved
//
// Version (command 0x13): the request has an empty payload; the reply's
// payload is the firmware version as ASCII text, 1..64 bytes.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace modex::xhand {

constexpr int kJoints = 12;
constexpr int kFingertips = 5;
constexpr int kTaxels = 120;
constexpr int kTipTemperatures = 20;

// The wire order of the joints (xhand.md); config/hands/xhand.yaml's actuators
// are these names with an "a_" prefix, in this order (checked at start-up).
extern const std::array<const char*, kJoints> kJointNames;

constexpr std::uint8_t kHostId = 0xFE;
constexpr std::uint8_t kBroadcastId = 0xFF;

enum Command : std::uint8_t {
  kCmdRealtime = 0x02,  // real-time command; the hand answers with its state
  kCmdVersion = 0x13,
};

enum Mode : std::uint16_t { kModePowerless = 0, kModePosition = 3, kModePowerful = 5 };
const char* modeName(std::uint16_t mode);

namespace layout {
constexpr std::uint8_t kHeader0 = 0x55, kHeader1 = 0xAA;
constexpr std::size_t kOffSource = 2, kOffDest = 3, kOffCommand = 4, kOffLength = 5;
constexpr std::size_t kHeaderSize = 7;  // through the length field
constexpr std::size_t kCrcSize = 2;
constexpr std::size_t kOverhead = kHeaderSize + kCrcSize;
constexpr std::uint16_t kCrcInit = 0xFFFF;

// command record
constexpr std::size_t kCmdJointSize = 20;
constexpr std::size_t kCmdId = 0, kCmdKp = 2, kCmdKi = 4, kCmdKd = 6, kCmdPosition = 8, kCmdTorMax = 12,
                      kCmdMode = 14;
constexpr std::size_t kCommandPayload = kJoints * kCmdJointSize;  // 240

// state records
constexpr std::size_t kStJointSize = 24;
constexpr std::size_t kStPosition = 0, kStTorque = 4, kStRawPosition = 6, kStTemperature = 8, kStErrComm = 10,
                      kStErrJoint = 12, kStErrTip = 14;
constexpr std::size_t kTipSize = 384;
constexpr std::size_t kTipFx = 0, kTipFy = 1, kTipFz = 2, kTipTaxels = 3, kTipTemps = 363,
                      kTipTemperature = 383;
constexpr std::size_t kStatePayload = kJoints * kStJointSize + kFingertips * kTipSize;  // 2208

constexpr std::size_t kVersionMax = 64;
// Largest payload the parser will wait for; a longer length field is a
// corrupted header, not a frame.
constexpr std::size_t kMaxPayload = 4096;
}  // namespace layout

static_assert(layout::kStatePayload == 2208, "state payload must match the field capture");
static_assert(layout::kCommandPayload == 240, "12 joint records of 20 bytes");

// CRC-16, poly 0x1021, MSB first, no reflection, no final xor.
std::uint16_t crc16(const std::uint8_t* data, std::size_t n, std::uint16_t init = layout::kCrcInit);

struct Frame {
  std::uint8_t source = kHostId;
  std::uint8_t dest = kBroadcastId;
  std::uint8_t command = kCmdRealtime;
  std::vector<std::uint8_t> payload;
};

// Bytes on the wire, CRC appended. Throws modex::Error on a payload over kMaxPayload.
std::vector<std::uint8_t> encodeFrame(const Frame& frame);

// Whether (source, dest, command, length) is a frame this protocol knows:
// one end is the host, the command is known and the length is the one that
// command carries in that direction. The parser accepts nothing else, so a
// corrupted length or command byte cannot make it wait for, or accept, a
// frame that cannot exist.
bool plausibleHeader(std::uint8_t source, std::uint8_t dest, std::uint8_t command, std::size_t length,
                     std::string* why = nullptr);

struct JointCommand {
  std::int16_t kp = 0, ki = 0, kd = 0;
  float position = 0;  // radians
  std::uint16_t tor_max = 0;
  std::uint16_t mode = kModePowerless;
};

struct HandCommand {
  std::array<JointCommand, kJoints> joints{};
};

struct JointState {
  float position = 0;  // radians
  std::int16_t torque = 0;
  std::uint16_t raw_position = 0;
  std::int16_t temperature = 0;  // degC
  std::uint16_t error_comm = 0, error_joint = 0, error_tip = 0;
};

struct Taxel {
  std::int8_t x = 0, y = 0;
  std::uint8_t z = 0;
};

struct Fingertip {
  std::int8_t fx = 0, fy = 0;
  std::uint8_t fz = 0;
  std::array<Taxel, kTaxels> taxels{};
  std::array<std::uint8_t, kTipTemperatures> temperatures{};
  std::uint8_t temperature = 0;
};

struct HandState {
  std::array<JointState, kJoints> joints{};
  std::array<Fingertip, kFingertips> tips{};
};

std::vector<std::uint8_t> encodeCommand(const HandCommand& command);
std::vector<std::uint8_t> encodeState(const HandState& state);
// Throw modex::Error naming the expected and actual payload length.
HandCommand decodeCommand(const std::vector<std::uint8_t>& payload);
HandState decodeState(const std::vector<std::uint8_t>& payload);

Frame commandFrame(std::uint8_t hand_id, const HandCommand& command);
Frame versionRequest(std::uint8_t hand_id);

struct ParserStats {
  std::uint64_t frames = 0;            // accepted
  std::uint64_t garbage_bytes = 0;     // skipped while hunting for a header
  std::uint64_t crc_errors = 0;        // complete frame, CRC mismatch
  std::uint64_t bad_headers = 0;       // 0x55 0xAA with an implausible id/command/length
  std::uint64_t oversize = 0;          // length field over kMaxPayload
  std::uint64_t truncated = 0;         // frame cut short: overtaken by a new header, or expired
};

// Incremental parser for a byte stream. feed() any chunking of the stream;
// complete frames come out in order. It resynchronises on the next 0x55 0xAA
// after garbage, and accepts a frame only when its header is plausible, its
// CRC matches and no plausible header starts inside it (a frame cut short and
// followed by the next one is thus counted as truncated, never glued).
class FrameParser {
 public:
  // Appends every complete frame found to *out.
  void feed(const std::uint8_t* data, std::size_t n, std::vector<Frame>* out);
  // The link went quiet (a reply timeout): a partial frame still buffered can
  // no longer complete; it is dropped and counted as truncated.
  void expire();
  void reset() { buffer_.clear(); }
  std::size_t buffered() const { return buffer_.size(); }
  const ParserStats& stats() const { return stats_; }

 private:
  // Tries to take one frame (or to discard bytes) at the buffer's front.
  // Returns false when more bytes are needed.
  bool step(std::vector<Frame>* out);
  std::vector<std::uint8_t> buffer_;
  ParserStats stats_;
};

}  // namespace modex::xhand

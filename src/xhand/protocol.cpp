#include "modex/xhand/protocol.h"

#include <algorithm>
#include <cstring>

#include "modex/core/error.h"

namespace modex::xhand {

const std::array<const char*, kJoints> kJointNames = {
    "thumb_bend", "thumb_rota1", "thumb_rota2", "index_bend", "index_1", "index_2",
    "mid_1",      "mid_2",       "ring_1",      "ring_2",     "pinky_1", "pinky_2"};

const char* modeName(std::uint16_t mode) {
  switch (mode) {
    case kModePowerless: return "powerless";
    case kModePosition: return "position";
    case kModePowerful: return "powerful";
    default: return "unknown";
  }
}

namespace {

// Table-driven CRC-16/0x1021, MSB first.
struct CrcTable {
  std::uint16_t t[256];
  CrcTable() {
    for (int i = 0; i < 256; ++i) {
      std::uint16_t c = static_cast<std::uint16_t>(i << 8);
      for (int b = 0; b < 8; ++b) c = static_cast<std::uint16_t>((c & 0x8000) ? (c << 1) ^ 0x1021 : (c << 1));
      t[i] = c;
    }
  }
};

void putU16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
std::uint16_t getU16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
void putI16(std::uint8_t* p, std::int16_t v) { putU16(p, static_cast<std::uint16_t>(v)); }
std::int16_t getI16(const std::uint8_t* p) { return static_cast<std::int16_t>(getU16(p)); }
void putF32(std::uint8_t* p, float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, 4);
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(u >> (8 * i));
}
float getF32(const std::uint8_t* p) {
  std::uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  float v;
  std::memcpy(&v, &u, 4);
  return v;
}

std::string hex(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02X", v);
  return b;
}

void checkLength(const char* what, const std::vector<std::uint8_t>& payload, std::size_t expected) {
  if (payload.size() != expected) {
    throw Error(std::string(what) + " payload has " + std::to_string(payload.size()) + " bytes, expected " +
                std::to_string(expected));
  }
}

}  // namespace

std::uint16_t crc16(const std::uint8_t* data, std::size_t n, std::uint16_t init) {
  static const CrcTable table;
  std::uint16_t crc = init;
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ table.t[((crc >> 8) ^ data[i]) & 0xFF]);
  }
  return crc;
}

std::vector<std::uint8_t> encodeFrame(const Frame& f) {
  using namespace layout;
  if (f.payload.size() > kMaxPayload) {
    throw Error("frame payload of " + std::to_string(f.payload.size()) + " bytes exceeds the maximum of " +
                std::to_string(kMaxPayload));
  }
  std::vector<std::uint8_t> out(kOverhead + f.payload.size());
  out[0] = kHeader0;
  out[1] = kHeader1;
  out[kOffSource] = f.source;
  out[kOffDest] = f.dest;
  out[kOffCommand] = f.command;
  putU16(&out[kOffLength], static_cast<std::uint16_t>(f.payload.size()));
  std::copy(f.payload.begin(), f.payload.end(), out.begin() + kHeaderSize);
  putU16(&out[kHeaderSize + f.payload.size()], crc16(out.data(), kHeaderSize + f.payload.size()));
  return out;
}

bool plausibleHeader(std::uint8_t source, std::uint8_t dest, std::uint8_t command, std::size_t length,
                     std::string* why) {
  auto no = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  const bool to_hand = source == kHostId && dest != kHostId;
  const bool to_host = dest == kHostId && source != kHostId && source != kBroadcastId;
  if (!to_hand && !to_host) return no("neither end is the host (source " + hex(source) + ", dest " + hex(dest) + ")");
  const std::string len = std::to_string(length);
  switch (command) {
    case kCmdRealtime:
      if (to_hand && length != layout::kCommandPayload) return no("real-time command with length " + len);
      if (to_host && length != layout::kStatePayload) return no("real-time state with length " + len);
      return true;
    case kCmdVersion:
      if (to_hand && length != 0) return no("version request with length " + len);
      if (to_host && (length < 1 || length > layout::kVersionMax)) return no("version reply with length " + len);
      return true;
    default:
      return no("unknown command " + hex(command));
  }
}

std::vector<std::uint8_t> encodeCommand(const HandCommand& c) {
  using namespace layout;
  std::vector<std::uint8_t> p(kCommandPayload, 0);
  for (int j = 0; j < kJoints; ++j) {
    std::uint8_t* r = &p[j * kCmdJointSize];
    const JointCommand& jc = c.joints[j];
    putI16(r + kCmdId, static_cast<std::int16_t>(j));
    putI16(r + kCmdKp, jc.kp);
    putI16(r + kCmdKi, jc.ki);
    putI16(r + kCmdKd, jc.kd);
    putF32(r + kCmdPosition, jc.position);
    putU16(r + kCmdTorMax, jc.tor_max);
    putU16(r + kCmdMode, jc.mode);
  }
  return p;
}

HandCommand decodeCommand(const std::vector<std::uint8_t>& p) {
  using namespace layout;
  checkLength("real-time command", p, kCommandPayload);
  HandCommand c;
  for (int j = 0; j < kJoints; ++j) {
    const std::uint8_t* r = &p[j * kCmdJointSize];
    if (getI16(r + kCmdId) != j) {
      throw Error("real-time command record " + std::to_string(j) + " carries joint id " +
                  std::to_string(getI16(r + kCmdId)));
    }
    JointCommand& jc = c.joints[j];
    jc.kp = getI16(r + kCmdKp);
    jc.ki = getI16(r + kCmdKi);
    jc.kd = getI16(r + kCmdKd);
    jc.position = getF32(r + kCmdPosition);
    jc.tor_max = getU16(r + kCmdTorMax);
    jc.mode = getU16(r + kCmdMode);
  }
  return c;
}

std::vector<std::uint8_t> encodeState(const HandState& s) {
  using namespace layout;
  std::vector<std::uint8_t> p(kStatePayload, 0);
  for (int j = 0; j < kJoints; ++j) {
    std::uint8_t* r = &p[j * kStJointSize];
    const JointState& js = s.joints[j];
    putF32(r + kStPosition, js.position);
    putI16(r + kStTorque, js.torque);
    putU16(r + kStRawPosition, js.raw_position);
    putI16(r + kStTemperature, js.temperature);
    putU16(r + kStErrComm, js.error_comm);
    putU16(r + kStErrJoint, js.error_joint);
    putU16(r + kStErrTip, js.error_tip);
  }
  for (int k = 0; k < kFingertips; ++k) {
    std::uint8_t* r = &p[kJoints * kStJointSize + k * kTipSize];
    const Fingertip& t = s.tips[k];
    r[kTipFx] = static_cast<std::uint8_t>(t.fx);
    r[kTipFy] = static_cast<std::uint8_t>(t.fy);
    r[kTipFz] = t.fz;
    for (int i = 0; i < kTaxels; ++i) {
      r[kTipTaxels + 3 * i] = static_cast<std::uint8_t>(t.taxels[i].x);
      r[kTipTaxels + 3 * i + 1] = static_cast<std::uint8_t>(t.taxels[i].y);
      r[kTipTaxels + 3 * i + 2] = t.taxels[i].z;
    }
    std::copy(t.temperatures.begin(), t.temperatures.end(), r + kTipTemps);
    r[kTipTemperature] = t.temperature;
  }
  return p;
}

HandState decodeState(const std::vector<std::uint8_t>& p) {
  using namespace layout;
  checkLength("real-time state", p, kStatePayload);
  HandState s;
  for (int j = 0; j < kJoints; ++j) {
    const std::uint8_t* r = &p[j * kStJointSize];
    JointState& js = s.joints[j];
    js.position = getF32(r + kStPosition);
    js.torque = getI16(r + kStTorque);
    js.raw_position = getU16(r + kStRawPosition);
    js.temperature = getI16(r + kStTemperature);
    js.error_comm = getU16(r + kStErrComm);
    js.error_joint = getU16(r + kStErrJoint);
    js.error_tip = getU16(r + kStErrTip);
  }
  for (int k = 0; k < kFingertips; ++k) {
    const std::uint8_t* r = &p[kJoints * kStJointSize + k * kTipSize];
    Fingertip& t = s.tips[k];
    t.fx = static_cast<std::int8_t>(r[kTipFx]);
    t.fy = static_cast<std::int8_t>(r[kTipFy]);
    t.fz = r[kTipFz];
    for (int i = 0; i < kTaxels; ++i) {
      t.taxels[i].x = static_cast<std::int8_t>(r[kTipTaxels + 3 * i]);
      t.taxels[i].y = static_cast<std::int8_t>(r[kTipTaxels + 3 * i + 1]);
      t.taxels[i].z = r[kTipTaxels + 3 * i + 2];
    }
    std::copy(r + kTipTemps, r + kTipTemps + xhand::kTipTemperatures, t.temperatures.begin());
    t.temperature = r[kTipTemperature];
  }
  return s;
}

Frame commandFrame(std::uint8_t hand_id, const HandCommand& command) {
  Frame f;
  f.source = kHostId;
  f.dest = hand_id;
  f.command = kCmdRealtime;
  f.payload = encodeCommand(command);
  return f;
}

Frame versionRequest(std::uint8_t hand_id) {
  Frame f;
  f.source = kHostId;
  f.dest = hand_id;
  f.command = kCmdVersion;
  return f;
}

// ---------------------------------------------------------------- parser

namespace {
// Position of the first plausible header starting in [from, to) whose seven
// header bytes are buffered, or `to`.
std::size_t findInnerHeader(const std::vector<std::uint8_t>& buf, std::size_t from, std::size_t to) {
  using namespace layout;
  for (std::size_t p = from; p < to && p + kHeaderSize <= buf.size(); ++p) {
    if (buf[p] != kHeader0 || buf[p + 1] != kHeader1) continue;
    if (plausibleHeader(buf[p + kOffSource], buf[p + kOffDest], buf[p + kOffCommand], getU16(&buf[p + kOffLength]))) {
      return p;
    }
  }
  return to;
}
}  // namespace

void FrameParser::feed(const std::uint8_t* data, std::size_t n, std::vector<Frame>* out) {
  buffer_.insert(buffer_.end(), data, data + n);
  while (step(out)) {
  }
}

bool FrameParser::step(std::vector<Frame>* out) {
  using namespace layout;
  auto drop = [&](std::size_t k) { buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<long>(k)); };
  const std::size_t n = buffer_.size();
  if (n == 0) return false;
  // hunt for 0x55 0xAA
  if (buffer_[0] != kHeader0 || (n >= 2 && buffer_[1] != kHeader1)) {
    const auto it = std::find(buffer_.begin() + 1, buffer_.end(), kHeader0);
    const std::size_t skip = static_cast<std::size_t>(it - buffer_.begin());
    stats_.garbage_bytes += skip;
    drop(skip);
    return skip > 0 && !buffer_.empty();
  }
  if (n < kHeaderSize) return false;
  const std::size_t len = getU16(&buffer_[kOffLength]);
  if (len > kMaxPayload) {
    ++stats_.oversize;
    drop(1);
    return true;
  }
  if (!plausibleHeader(buffer_[kOffSource], buffer_[kOffDest], buffer_[kOffCommand], len)) {
    ++stats_.bad_headers;
    drop(1);
    return true;
  }
  const std::size_t total = kOverhead + len;
  // A plausible header inside the span means this frame was cut short and the
  // next one began: never glue the two into one.
  // (A header may start in the span's last bytes, its rest beyond: a frame
  // that lost a few bytes mid-way, glued to the start of the next.)
  const std::size_t inner = findInnerHeader(buffer_, 2, std::min(n, total));
  if (inner < std::min(n, total)) {
    ++stats_.truncated;
    drop(inner);
    return true;
  }
  if (n < total) return false;
  const std::uint16_t crc = getU16(&buffer_[total - kCrcSize]);
  if (crc != crc16(buffer_.data(), total - kCrcSize)) {
    ++stats_.crc_errors;
    drop(2);  // a real header may still follow inside; hunt from here
    return true;
  }
  Frame f;
  f.source = buffer_[kOffSource];
  f.dest = buffer_[kOffDest];
  f.command = buffer_[kOffCommand];
  f.payload.assign(buffer_.begin() + kHeaderSize, buffer_.begin() + static_cast<long>(total - kCrcSize));
  out->push_back(std::move(f));
  ++stats_.frames;
  drop(total);
  return true;
}

void FrameParser::expire() {
  if (buffer_.empty()) return;
  if (buffer_[0] == layout::kHeader0) {
    ++stats_.truncated;
  } else {
    stats_.garbage_bytes += buffer_.size();
  }
  buffer_.clear();
}

}  // namespace modex::xhand

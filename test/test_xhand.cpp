// Unit tests of the XHAND library: codec, CRC, stream parser (resync, fuzz,
// truncation), CAN segmentation on the in-process bus, the bridge's logic
// (mapping, limits, watchdog, e-stop, reading validation, reconnect) and the
// emulator over a pseudo-terminal.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <thread>

#include "modex/core/error.h"
#include "modex/xhand/bridge.h"
#include "modex/core/object_scene.h"
#include "modex/xhand/emulator.h"

using namespace modex;
using namespace modex::xhand;

namespace {

const HandDescription& xhandHand() {
  static const HandDescription d = loadHand("xhand");
  return d;
}

std::vector<std::uint8_t> bytesOf(const std::string& s) { return {s.begin(), s.end()}; }

HandCommand sampleCommand(std::mt19937_64& rng) {
  std::uniform_int_distribution<int> i16(-32768, 32767), u16(0, 65535);
  std::uniform_real_distribution<float> pos(-2.0f, 2.0f);
  HandCommand c;
  for (auto& j : c.joints) {
    j.kp = static_cast<std::int16_t>(i16(rng));
    j.ki = static_cast<std::int16_t>(i16(rng));
    j.kd = static_cast<std::int16_t>(i16(rng));
    j.position = pos(rng);
    j.tor_max = static_cast<std::uint16_t>(u16(rng));
    j.mode = static_cast<std::uint16_t>(u16(rng));
  }
  return c;
}

HandState sampleState(std::mt19937_64& rng) {
  std::uniform_int_distribution<int> b(0, 255), u16(0, 65535);
  std::uniform_real_distribution<float> pos(-2.0f, 2.0f);
  HandState s;
  for (auto& j : s.joints) {
    j.position = pos(rng);
    j.torque = static_cast<std::int16_t>(u16(rng));
    j.raw_position = static_cast<std::uint16_t>(u16(rng));
    j.temperature = static_cast<std::int16_t>(u16(rng));
    j.error_comm = static_cast<std::uint16_t>(u16(rng));
    j.error_joint = static_cast<std::uint16_t>(u16(rng));
    j.error_tip = static_cast<std::uint16_t>(u16(rng));
  }
  for (auto& t : s.tips) {
    t.fx = static_cast<std::int8_t>(b(rng));
    t.fy = static_cast<std::int8_t>(b(rng));
    t.fz = static_cast<std::uint8_t>(b(rng));
    for (auto& x : t.taxels) x = {static_cast<std::int8_t>(b(rng)), static_cast<std::int8_t>(b(rng)),
                                  static_cast<std::uint8_t>(b(rng))};
    for (auto& x : t.temperatures) x = static_cast<std::uint8_t>(b(rng));
    t.temperature = static_cast<std::uint8_t>(b(rng));
  }
  return s;
}

Frame stateFrame(std::uint8_t id, const HandState& s) {
  Frame f;
  f.source = id;
  f.dest = kHostId;
  f.command = kCmdRealtime;
  f.payload = encodeState(s);
  return f;
}

bool sameCommand(const HandCommand& a, const HandCommand& b) {
  for (int j = 0; j < kJoints; ++j) {
    const auto &x = a.joints[j], &y = b.joints[j];
    if (x.kp != y.kp || x.ki != y.ki || x.kd != y.kd || x.position != y.position || x.tor_max != y.tor_max ||
        x.mode != y.mode)
      return false;
  }
  return true;
}

// A host-side transport wired straight to an emulator: write() is the
// emulator receiving, its reply is what read() returns. No threads, no timing.
class DirectTransport : public Transport {
 public:
  explicit DirectTransport(Emulator* emu) : emu_(emu) {}
  void open() override {
    if (fail_opens > 0) {
      --fail_opens;
      ++open_attempts;
      throw TransportError("test device /dev/ttyTEST missing");
    }
    ++open_attempts;
    open_ = true;
  }
  void close() override { open_ = false; }
  bool isOpen() const override { return open_; }
  void write(const std::uint8_t* d, std::size_t n) override {
    if (vanish) throw TransportError("test device /dev/ttyTEST vanished");
    const auto r = emu_->receive(d, n);
    pending_.insert(pending_.end(), r.begin(), r.end());
  }
  std::size_t read(std::uint8_t* buf, std::size_t cap, std::chrono::microseconds) override {
    const std::size_t n = std::min(cap, pending_.size());
    std::copy(pending_.begin(), pending_.begin() + static_cast<long>(n), buf);
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<long>(n));
    return n;
  }
  std::string describe() const override { return "direct"; }
  int fail_opens = 0, open_attempts = 0;
  bool vanish = false;

 private:
  Emulator* emu_;
  bool open_ = false;
  std::deque<std::uint8_t> pending_;
};

// A clock the test moves by hand; read() of DirectTransport never waits, so
// the client's reply timeout passes only when the test advances it... except
// that awaitReply loops on the clock: advance it on every read.
struct FakeClock {
  double t = 100.0;
  Clock clock() {
    return [this] { return t; };
  }
};

class TickingTransport : public DirectTransport {
 public:
  TickingTransport(Emulator* e, FakeClock* c) : DirectTransport(e), c_(c) {}
  std::size_t read(std::uint8_t* buf, std::size_t cap, std::chrono::microseconds timeout) override {
    const std::size_t n = DirectTransport::read(buf, cap, timeout);
    if (n == 0) c_->t += timeout.count() / 1e6;  // waiting for nothing costs the time waited
    return n;
  }

 private:
  FakeClock* c_;
};

std::vector<double> actionOf(double v) { return std::vector<double>(kJoints, v); }

}  // namespace

// ---------------------------------------------------------------- CRC, codec

TEST(XhandCrc, MatchesTheCatalogueVectors) {
  const auto check = bytesOf("123456789");
  EXPECT_EQ(crc16(check.data(), check.size()), 0x29B1) << "CRC-16/CCITT-FALSE";
  EXPECT_EQ(crc16(check.data(), check.size(), 0x0000), 0x31C3) << "CRC-16/XMODEM (init 0)";
  EXPECT_EQ(crc16(nullptr, 0), 0xFFFF);
  const std::uint8_t a = 'A';
  EXPECT_EQ(crc16(&a, 1), 0xB915);
}

TEST(XhandCodec, FrameBytesFollowTheDocumentedLayout) {
  const auto bytes = encodeFrame(versionRequest(0x03));
  ASSERT_EQ(bytes.size(), 9u);
  EXPECT_EQ(bytes[0], 0x55);
  EXPECT_EQ(bytes[1], 0xAA);
  EXPECT_EQ(bytes[2], 0xFE);
  EXPECT_EQ(bytes[3], 0x03);
  EXPECT_EQ(bytes[4], 0x13);
  EXPECT_EQ(bytes[5], 0x00);
  EXPECT_EQ(bytes[6], 0x00);
  const std::uint16_t crc = crc16(bytes.data(), 7);
  EXPECT_EQ(bytes[7], crc & 0xFF) << "CRC low byte first";
  EXPECT_EQ(bytes[8], crc >> 8);

  HandCommand c;
  c.joints[1].kp = 0x0102;
  c.joints[1].position = 1.0f;  // 0x3F800000
  c.joints[1].tor_max = 350;
  c.joints[1].mode = kModePowerful;
  const auto f = encodeFrame(commandFrame(0, c));
  ASSERT_EQ(f.size(), 7u + 240u + 2u);
  EXPECT_EQ(f[5], 240);
  EXPECT_EQ(f[6], 0);
  const std::uint8_t* r = &f[7 + 20];
  EXPECT_EQ(r[0], 1) << "joint id";
  EXPECT_EQ(r[2], 0x02);
  EXPECT_EQ(r[3], 0x01);
  EXPECT_EQ(r[8], 0x00);
  EXPECT_EQ(r[10], 0x80);
  EXPECT_EQ(r[11], 0x3F);
  EXPECT_EQ(r[12] | (r[13] << 8), 350);
  EXPECT_EQ(r[14], 5);
}

TEST(XhandCodec, CommandAndStateRoundTripThroughTheParser) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 20; ++i) {
    const HandCommand c = sampleCommand(rng);
    const HandState s = sampleState(rng);
    std::vector<std::uint8_t> stream = encodeFrame(commandFrame(2, c));
    const auto sb = encodeFrame(stateFrame(2, s));
    stream.insert(stream.end(), sb.begin(), sb.end());
    FrameParser p;
    std::vector<Frame> out;
    p.feed(stream.data(), stream.size(), &out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_TRUE(sameCommand(decodeCommand(out[0].payload), c));
    EXPECT_EQ(encodeState(decodeState(out[1].payload)), encodeState(s));
    EXPECT_EQ(out[1].source, 2);
    EXPECT_EQ(out[1].dest, kHostId);
  }
}

TEST(XhandCodec, WrongPayloadLengthsAreClearErrors) {
  try {
    decodeState(std::vector<std::uint8_t>(100));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("100 bytes, expected 2208"), std::string::npos) << e.what();
  }
  EXPECT_THROW(decodeCommand(std::vector<std::uint8_t>(239)), Error);
  std::string why;
  EXPECT_FALSE(plausibleHeader(kHostId, 0, 0x77, 0, &why));
  EXPECT_NE(why.find("unknown command 0x77"), std::string::npos);
  EXPECT_FALSE(plausibleHeader(0, kHostId, kCmdRealtime, 2000, &why));
  EXPECT_NE(why.find("2000"), std::string::npos);
}

// ---------------------------------------------------------------- parser

TEST(XhandParser, ResynchronisesAfterGarbage) {
  std::mt19937_64 rng(1);
  const auto a = encodeFrame(stateFrame(0, sampleState(rng)));
  const auto b = encodeFrame(commandFrame(0, sampleCommand(rng)));
  std::vector<std::uint8_t> stream = {0x00, 0x55, 0x13, 0x55, 0x55, 0xAA, 0x01};  // header fragments
  stream.insert(stream.end(), a.begin(), a.end());
  for (int i = 0; i < 50; ++i) stream.push_back(static_cast<std::uint8_t>(i * 37));
  stream.insert(stream.end(), b.begin(), b.end());
  // byte by byte and in one piece give the same result
  for (bool bytewise : {false, true}) {
    FrameParser p;
    std::vector<Frame> out;
    if (bytewise) {
      for (auto x : stream) p.feed(&x, 1, &out);
    } else {
      p.feed(stream.data(), stream.size(), &out);
    }
    ASSERT_EQ(out.size(), 2u) << "bytewise " << bytewise;
    EXPECT_EQ(encodeFrame(out[0]), a);
    EXPECT_EQ(encodeFrame(out[1]), b);
    EXPECT_GT(p.stats().garbage_bytes, 50u);
    EXPECT_EQ(p.stats().crc_errors, 0u);
  }
}

TEST(XhandParser, RejectsCrcErrorsAndKeepsTheNextFrame) {
  std::mt19937_64 rng(2);
  auto bad = encodeFrame(stateFrame(0, sampleState(rng)));
  const auto good = encodeFrame(stateFrame(0, sampleState(rng)));
  bad[500] ^= 0x10;
  std::vector<std::uint8_t> stream = bad;
  stream.insert(stream.end(), good.begin(), good.end());
  FrameParser p;
  std::vector<Frame> out;
  p.feed(stream.data(), stream.size(), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(encodeFrame(out[0]), good);
  EXPECT_EQ(p.stats().crc_errors, 1u);
  // a flipped CRC byte is a CRC error too
  auto bad_crc = good;
  bad_crc.back() ^= 0x01;
  out.clear();
  p.feed(bad_crc.data(), bad_crc.size(), &out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(p.stats().crc_errors, 2u);
}

TEST(XhandParser, TruncatedFramesAreCountedAndNeverGlued) {
  std::mt19937_64 rng(3);
  const auto a = encodeFrame(stateFrame(0, sampleState(rng)));
  const auto b = encodeFrame(stateFrame(0, sampleState(rng)));
  std::vector<std::uint8_t> stream(a.begin(), a.begin() + 1000);  // cut mid-payload
  stream.insert(stream.end(), b.begin(), b.end());
  FrameParser p;
  std::vector<Frame> out;
  p.feed(stream.data(), stream.size(), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(encodeFrame(out[0]), b);
  EXPECT_EQ(p.stats().truncated, 1u);
  // a partial frame at a reply timeout
  out.clear();
  p.feed(a.data(), 600, &out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(p.buffered(), 600u);
  p.expire();
  EXPECT_EQ(p.stats().truncated, 2u);
  EXPECT_EQ(p.buffered(), 0u);
  p.feed(a.data(), a.size(), &out);
  EXPECT_EQ(out.size(), 1u);
}

TEST(XhandParser, OversizeAndImplausibleHeadersDoNotStallIt) {
  std::mt19937_64 rng(4);
  const auto good = encodeFrame(commandFrame(0, sampleCommand(rng)));
  std::vector<std::uint8_t> stream = {0x55, 0xAA, 0xFE, 0x00, 0x02, 0xFF, 0xFF};  // 65535-byte length
  stream.insert(stream.end(), {0x55, 0xAA, 0xFE, 0x00, 0x42, 0x10, 0x00});     // unknown command
  stream.insert(stream.end(), good.begin(), good.end());
  FrameParser p;
  std::vector<Frame> out;
  p.feed(stream.data(), stream.size(), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(p.stats().oversize, 1u);
  EXPECT_EQ(p.stats().bad_headers, 1u);
  EXPECT_EQ(p.buffered(), 0u);
}

// Random corruption of a random stream. Each corrupted frame gets one of the
// error patterns a 16-bit CRC with structural checks must catch: 1 to 3 bit
// flips, a burst of up to 16 bits, a cut (the rest of the frame lost, the
// next frame following), random garbage between frames, garbage that starts
// with a plausible header. Every accepted frame must be byte-identical to an
// intact frame that was sent, and every intact frame must be recovered.
// (Other patterns, e.g. a byte lost mid-frame, are caught with probability
// 1 - 2^-16 by the CRC alone: docs/xhand.md.)
TEST(XhandParser, FuzzNoCorruptedFrameIsEverAccepted) {
  std::mt19937_64 rng(12345);
  std::uniform_int_distribution<int> kind(0, 7), byte(0, 255);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::uint8_t> stream;
  std::multiset<std::vector<std::uint8_t>> intact;
  int corrupted = 0;
  for (int i = 0; i < 3000; ++i) {
    std::vector<std::uint8_t> f;
    switch (i % 3) {
      case 0: f = encodeFrame(stateFrame(static_cast<std::uint8_t>(i % 4), sampleState(rng))); break;
      case 1: f = encodeFrame(commandFrame(static_cast<std::uint8_t>(i % 4), sampleCommand(rng))); break;
      default: {
        Frame v;
        v.source = 1;
        v.dest = kHostId;
        v.command = kCmdVersion;
        v.payload = bytesOf("v" + std::to_string(i));
        f = encodeFrame(v);
      }
    }
    const int k = kind(rng);
    std::uniform_int_distribution<std::size_t> pos(0, f.size() - 1);
    if (k == 0) {  // 1..3 bit flips anywhere in the frame
      const int flips = 1 + static_cast<int>(u(rng) * 3);
      std::set<std::pair<std::size_t, int>> done;
      while (static_cast<int>(done.size()) < flips) done.insert({pos(rng), byte(rng) % 8});
      for (auto [p, b] : done) f[p] ^= static_cast<std::uint8_t>(1u << b);
      ++corrupted;
    } else if (k == 1) {  // a burst of up to 16 bits: two adjacent bytes overwritten
      const std::size_t p = std::min(pos(rng), f.size() - 2);
      const auto o0 = f[p], o1 = f[p + 1];
      f[p] = static_cast<std::uint8_t>(byte(rng));
      f[p + 1] = static_cast<std::uint8_t>(byte(rng));
      if (f[p] == o0 && f[p + 1] == o1) f[p] ^= 0x01;  // make sure it is an error
      ++corrupted;
    } else if (k == 2) {  // cut short
      f.resize(1 + pos(rng) % (f.size() - 1));
      ++corrupted;
    } else if (k == 6 && f.size() > 40) {  // 1..6 bytes lost mid-frame, the next frame glued on
      const std::size_t at = 7 + pos(rng) % (f.size() - 16);
      f.erase(f.begin() + static_cast<long>(at), f.begin() + static_cast<long>(at + 1 + pos(rng) % 6));
      ++corrupted;
    } else if (k == 3) {  // garbage before an intact frame
      std::vector<std::uint8_t> g(1 + static_cast<std::size_t>(u(rng) * 200));
      for (auto& x : g) x = static_cast<std::uint8_t>(u(rng) < 0.2 ? (u(rng) < 0.5 ? 0x55 : 0xAA) : byte(rng));
      stream.insert(stream.end(), g.begin(), g.end());
      intact.insert(f);
    } else if (k == 4) {  // a plausible header whose frame never comes, before an intact frame
      const std::vector<std::uint8_t> h = {0x55, 0xAA, 0x00, 0xFE, 0x02, 0xA0, 0x08, 1, 2, 3};
      stream.insert(stream.end(), h.begin(), h.end());
      intact.insert(f);
    } else {
      intact.insert(f);
    }
    stream.insert(stream.end(), f.begin(), f.end());
  }
  for (bool chunked : {false, true}) {
    FrameParser p;
    std::vector<Frame> out;
    std::uniform_int_distribution<std::size_t> chunk(1, 700);
    for (std::size_t at = 0; at < stream.size();) {
      const std::size_t n = chunked ? std::min(chunk(rng), stream.size() - at) : stream.size();
      p.feed(stream.data() + at, n, &out);
      at += n;
    }
    p.expire();
    std::multiset<std::vector<std::uint8_t>> accepted;
    for (const auto& f : out) {
      const auto bytes = encodeFrame(f);
      ASSERT_EQ(intact.count(bytes), 1u) << "a frame that was never sent intact was accepted (chunked " << chunked
                                         << ")";
      accepted.insert(bytes);
    }
    EXPECT_EQ(accepted, intact) << "every intact frame is recovered (chunked " << chunked << ")";
    const auto& s = p.stats();
    EXPECT_GT(s.crc_errors, 0u);
    EXPECT_GT(s.truncated, 0u);
    EXPECT_GT(s.garbage_bytes, 0u);
  }
  EXPECT_GT(corrupted, 1000);
}

// ---------------------------------------------------------------- CAN

TEST(XhandCan, SegmentationRoundTripsEveryLength) {
  std::mt19937_64 rng(5);
  for (std::size_t n : {1, 6, 7, 8, 13, 14, 15, 100, 2217, 4095}) {
    std::vector<std::uint8_t> msg(n);
    for (auto& b : msg) b = static_cast<std::uint8_t>(rng());
    const auto frames = segment(0x123, msg.data(), n);
    EXPECT_EQ(frames.size(), n <= 7 ? 1u : 1u + (n - 6 + 6) / 7) << n;
    Reassembler r;
    std::vector<std::uint8_t> got;
    for (size_t i = 0; i < frames.size(); ++i) {
      EXPECT_EQ(frames[i].id, 0x123u);
      EXPECT_LE(frames[i].len, 8);
      const bool done = r.push(frames[i], &got);
      EXPECT_EQ(done, i + 1 == frames.size());
    }
    EXPECT_EQ(got, msg) << n;
  }
  EXPECT_EQ(segment(1, std::vector<std::uint8_t>(20).data(), 20)[2].data[0], 0x22);
  EXPECT_THROW(segment(1, nullptr, 0), Error);
  EXPECT_THROW(segment(1, std::vector<std::uint8_t>(4096).data(), 4096), Error);
}

TEST(XhandCan, FrameCrossesTheInProcessBusAndALostConsecutiveFrameDropsIt) {
  auto bus = std::make_shared<InProcessCanBus>();
  CanTransport hand(bus->endpoint(kCanIdToHand + 2), kCanIdToHost + 2);
  CanTransport host(bus->endpoint(kCanIdToHost + 2), kCanIdToHand + 2);
  CanTransport other(bus->endpoint(kCanIdToHost + 3), kCanIdToHand + 3);  // another hand's traffic
  hand.open();
  host.open();
  other.open();
  std::mt19937_64 rng(6);
  const auto first = encodeFrame(stateFrame(2, sampleState(rng)));
  const auto second = encodeFrame(stateFrame(2, sampleState(rng)));
  int count = 0;
  bus->setDropHook([&](const CanFrame& f) { return f.id == kCanIdToHost + 2 && ++count == 10; });
  hand.write(first.data(), first.size());  // loses its 10th CAN frame
  hand.write(second.data(), second.size());
  FrameParser parser;
  std::vector<Frame> out;
  std::vector<std::uint8_t> buf(8192);
  for (int i = 0; i < 10; ++i) {
    const auto n = host.read(buf.data(), buf.size(), std::chrono::milliseconds(20));
    parser.feed(buf.data(), n, &out);
  }
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(encodeFrame(out[0]), second);
  EXPECT_EQ(host.reassembly().sequence_errors, 1u);
  EXPECT_EQ(host.reassembly().messages, 1u);
  EXPECT_EQ(other.read(buf.data(), buf.size(), std::chrono::milliseconds(5)), 0u) << "filtered by id";
}

TEST(XhandCan, InterruptedMessagesAndStrayFramesAreCounted) {
  Reassembler r;
  std::vector<std::uint8_t> got;
  std::vector<std::uint8_t> msg(30, 7);
  auto fs = segment(1, msg.data(), msg.size());
  r.push(fs[0], &got);
  r.push(fs[1], &got);
  auto single = segment(1, msg.data(), 3);
  EXPECT_TRUE(r.push(single[0], &got));
  EXPECT_EQ(got.size(), 3u);
  EXPECT_EQ(r.stats().interrupted, 1u);
  EXPECT_FALSE(r.push(fs[2], &got));
  EXPECT_EQ(r.stats().stray, 1u);
}

TEST(XhandCan, MissingInterfaceIsNamed) {
  SocketCanLink link("nocan7", kCanIdToHost);
  try {
    link.open();
    FAIL();
  } catch (const TransportError& e) {
    EXPECT_NE(std::string(e.what()).find("'nocan7' not found"), std::string::npos) << e.what();
  }
}

// The emulated hand (id 4) serving on its end of an in-process CAN bus, from a thread.
struct EmulatorOnCanBus {
  Emulator emu{xhandHand(), 4};
  std::shared_ptr<InProcessCanBus> bus = std::make_shared<InProcessCanBus>();
  CanTransport device{bus->endpoint(kCanIdToHand + 4), kCanIdToHost + 4};
  std::atomic<bool> stop{false};
  std::thread server;

  EmulatorOnCanBus() {
    device.open();
    server = std::thread([this] {
      while (!stop) emu.serve(device, 5);
    });
  }
  ~EmulatorOnCanBus() { stopServing(); }
  void stopServing() {
    stop = true;
    if (server.joinable()) server.join();
  }
  // the host's end, for a client
  std::unique_ptr<CanTransport> hostTransport() {
    return std::make_unique<CanTransport>(bus->endpoint(kCanIdToHost + 4), kCanIdToHand + 4);
  }
};

TEST(XhandCan, ClientTalksToTheEmulatorOverTheBus) {
  EmulatorOnCanBus rig;
  ClientConfig cfg;
  cfg.hand_id = 4;
  cfg.reply_timeout = 0.5;
  XhandClient client(rig.hostTransport(), cfg, steadyClock());
  HandCommand c;
  const auto s = client.exchange(c);
  rig.stopServing();
  ASSERT_TRUE(s.has_value()) << client.stats().last_error;
  EXPECT_EQ(client.stats().version, Emulator::kVersion);
  EXPECT_TRUE(std::isfinite(s->joints[5].position));
}

TEST(XhandCan, ALateReplyTimesOutAndIsDrainedNotTakenForTheNextOne) {
  EmulatorOnCanBus rig;
  ClientConfig cfg;
  cfg.hand_id = 4;
  cfg.reply_timeout = 0.5;
  XhandClient client(rig.hostTransport(), cfg, steadyClock());
  ASSERT_TRUE(client.exchange(HandCommand{}).has_value());  // connects (version) and one cycle
  cfg.reply_timeout = 0.03;
  XhandClient fast(rig.hostTransport(), cfg, steadyClock());
  EmulatorFaults slow;
  slow.delay_ms = 150;  // every reply comes 5x later than the client waits
  rig.emu.setFaults(slow);
  EXPECT_FALSE(fast.exchange(HandCommand{}).has_value()) << "the version reply is late too";
  EXPECT_FALSE(fast.exchange(HandCommand{}).has_value());
  EXPECT_GE(fast.stats().timeouts, 2u);
  rig.emu.setFaults(EmulatorFaults{});
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // the late replies have landed by now
  const auto frames_before = fast.stats().parser.frames;
  const auto replies_before = fast.stats().replies;
  EXPECT_TRUE(fast.exchange(HandCommand{}).has_value());
  rig.stopServing();
  EXPECT_EQ(fast.stats().replies, replies_before + 1);
  // the late version reply and two late state replies were drained before the request, not taken for its reply
  EXPECT_EQ(fast.stats().parser.frames, frames_before + 3 + 1);
}

// ---------------------------------------------------------------- bridge logic

TEST(XhandModel, LoadsLimitsFromTheUrdfInWireOrder) {
  const XhandModel m = XhandModel::load(xhandHand());
  ASSERT_EQ(m.limits.size(), 12u);
  EXPECT_EQ(m.joint_names[3], "index_bend");
  EXPECT_DOUBLE_EQ(m.limits[3].lower, -0.174);
  EXPECT_DOUBLE_EQ(m.limits[1].upper, 1.745);
  HandDescription wrong = xhandHand();
  std::swap(wrong.actuators[0], wrong.actuators[1]);
  try {
    XhandModel::load(wrong);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a_thumb_bend"), std::string::npos) << e.what();
  }
}

TEST(XhandMapping, NormalisedActionsMapOntoTheJointLimits) {
  const XhandModel m = XhandModel::load(xhandHand());
  CommandMapper map(m.limits);
  Joints t;
  std::string why;
  ASSERT_TRUE(map.map(actionOf(-1.0), &t, &why));
  for (int j = 0; j < kJoints; ++j) EXPECT_DOUBLE_EQ(t[j], m.limits[j].lower);
  ASSERT_TRUE(map.map(actionOf(1.0), &t, &why));
  for (int j = 0; j < kJoints; ++j) EXPECT_DOUBLE_EQ(t[j], m.limits[j].upper);
  ASSERT_TRUE(map.map(actionOf(0.0), &t, &why));
  EXPECT_NEAR(t[1], 0.5 * (-0.698 + 1.745), 1e-12);
  const Joints back = map.normalise(t);
  EXPECT_NEAR(back[1], 0.0, 1e-12);

  auto a = actionOf(0.0);
  a[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(map.map(a, &t, &why));
  EXPECT_NE(why.find("action[3] (index_bend) is not finite"), std::string::npos) << why;
  a[3] = 1.5;
  EXPECT_FALSE(map.map(a, &t, &why));
  EXPECT_NE(why.find("outside [-1, 1]"), std::string::npos) << why;
  EXPECT_FALSE(map.map(std::vector<double>(11, 0.0), &t, &why));
  EXPECT_NE(why.find("11 values"), std::string::npos) << why;
  EXPECT_DOUBLE_EQ(map.clampToLimits(0, 9.0), m.limits[0].upper);
  EXPECT_DOUBLE_EQ(map.clampToLimits(0, -9.0), m.limits[0].lower);
}

TEST(XhandWatchdog, FiresWithinItsTimeoutThenGoesPowerless) {
  Watchdog w(0.5, 1.0);
  EXPECT_EQ(w.state(0.0), ControlState::kPowerless) << "never commanded";
  w.feed(10.0);
  EXPECT_EQ(w.state(10.49), ControlState::kActive);
  EXPECT_EQ(w.state(10.51), ControlState::kHold);
  EXPECT_EQ(w.state(11.49), ControlState::kHold);
  EXPECT_EQ(w.state(11.51), ControlState::kPowerless);
  EXPECT_THROW(Watchdog(0.0, 1.0), Error);
  EXPECT_THROW(Watchdog(0.5, -1.0), Error);
}

TEST(XhandController, CommandsHoldsThenReleasesAndNeverSendsNonFinite) {
  const XhandModel m = XhandModel::load(xhandHand());
  FakeClock clock;
  Gains g;
  Controller c(CommandMapper(m.limits), g, Watchdog(0.5, 1.0), clock.clock());
  Joints measured{};
  for (int j = 0; j < kJoints; ++j) measured[j] = m.limits[j].lower + 0.1;
  EXPECT_EQ(c.next(measured).joints[0].mode, kModePowerless) << "no command yet";
  ASSERT_TRUE(c.setAction(actionOf(1.0), nullptr));
  HandCommand cmd = c.next(measured);
  EXPECT_EQ(c.state(), ControlState::kActive);
  for (int j = 0; j < kJoints; ++j) {
    EXPECT_EQ(cmd.joints[j].mode, kModePosition);
    EXPECT_FLOAT_EQ(cmd.joints[j].position, static_cast<float>(m.limits[j].upper));
    EXPECT_EQ(cmd.joints[j].kp, 300);
  }
  // a refused command changes nothing and is counted
  auto bad = actionOf(0.0);
  bad[0] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(c.setAction(bad, nullptr));
  EXPECT_EQ(c.refused(), 1u);
  EXPECT_FLOAT_EQ(c.next(measured).joints[0].position, static_cast<float>(m.limits[0].upper));
  // commands stop: hold where the hand was when they stopped
  clock.t += 0.6;
  cmd = c.next(measured);
  EXPECT_EQ(c.state(), ControlState::kHold);
  EXPECT_FLOAT_EQ(cmd.joints[4].position, static_cast<float>(measured[4]));
  EXPECT_EQ(cmd.joints[4].mode, kModePosition);
  Joints moved = measured;
  moved[4] += 0.2;
  EXPECT_FLOAT_EQ(c.next(moved).joints[4].position, static_cast<float>(measured[4])) << "hold target is latched";
  clock.t += 1.0;
  EXPECT_EQ(c.next(moved).joints[4].mode, kModePowerless);
  EXPECT_EQ(c.state(), ControlState::kPowerless);
  // a reading out of range is clamped before it can become a hold target
  ASSERT_TRUE(c.setAction(actionOf(0.0), nullptr));
  clock.t += 0.6;
  Joints wild = measured;
  wild[0] = 50.0;
  EXPECT_FLOAT_EQ(c.next(wild).joints[0].position, static_cast<float>(m.limits[0].upper));
}

TEST(XhandController, EstopLatchesPowerlessUntilReleasedAndCommandedAgain) {
  const XhandModel m = XhandModel::load(xhandHand());
  FakeClock clock;
  Controller c(CommandMapper(m.limits), Gains{}, Watchdog(0.5, 1.0), clock.clock());
  Joints q{};
  ASSERT_TRUE(c.setAction(actionOf(0.5), nullptr));
  EXPECT_EQ(c.next(q).joints[0].mode, kModePosition);
  c.setEstop(true);
  EXPECT_EQ(c.next(q).joints[0].mode, kModePowerless);
  ASSERT_TRUE(c.setAction(actionOf(0.5), nullptr));
  EXPECT_EQ(c.next(q).joints[0].mode, kModePowerless) << "latched: fresh commands do not release it";
  c.setEstop(false);
  EXPECT_EQ(c.next(q).joints[0].mode, kModePowerless) << "release alone does not move the hand";
  ASSERT_TRUE(c.setAction(actionOf(0.5), nullptr));
  EXPECT_EQ(c.next(q).joints[0].mode, kModePosition);
}

TEST(XhandValidation, RefusesNonFiniteOutOfRangeAndZeroFilledReadings) {
  const XhandModel m = XhandModel::load(xhandHand());
  HandState s;
  std::string why;
  EXPECT_FALSE(validateReading(s, m.limits, 0.3, &why));
  EXPECT_NE(why.find("zero-filled"), std::string::npos);
  for (auto& j : s.joints) j.temperature = 35;
  EXPECT_TRUE(validateReading(s, m.limits, 0.3, &why)) << why;
  s.joints[7].position = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(validateReading(s, m.limits, 0.3, &why));
  EXPECT_NE(why.find("mid_2 position is not finite"), std::string::npos) << why;
  s.joints[7].position = 2.5f;  // mid_2 upper limit 1.919 + 0.3
  EXPECT_FALSE(validateReading(s, m.limits, 0.3, &why));
  EXPECT_NE(why.find("mid_2"), std::string::npos);
  s.joints[7].position = 2.1f;
  EXPECT_TRUE(validateReading(s, m.limits, 0.3, &why));
}

// ---------------------------------------------------------------- client and bridge against the emulator

TEST(XhandClient, WrongHandIdIsCountedAndNotUsed) {
  Emulator emu(xhandHand(), 1);
  FakeClock clock;
  ClientConfig cfg;
  cfg.hand_id = 1;
  auto t = std::make_unique<TickingTransport>(&emu, &clock);
  XhandClient client(std::move(t), cfg, clock.clock());
  EXPECT_TRUE(client.exchange(HandCommand{}).has_value());
  EmulatorFaults f;
  f.answer_as = 7;
  emu.setFaults(f);
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  EXPECT_EQ(client.stats().wrong_id, 1u);
  EXPECT_EQ(client.stats().seen_id, 7);
  EXPECT_EQ(client.stats().timeouts, 1u);
  // broadcast id: any hand that answers is taken
  Emulator emu2(xhandHand(), 9);
  cfg.hand_id = kBroadcastId;
  XhandClient any(std::make_unique<TickingTransport>(&emu2, &clock), cfg, clock.clock());
  EXPECT_TRUE(any.exchange(HandCommand{}).has_value());
  EXPECT_EQ(any.stats().seen_id, 9);
}

TEST(XhandClient, EmulatorFaultsAreCountedAndNeverReturnedAsState) {
  Emulator emu(xhandHand(), 0, 3);
  FakeClock clock;
  ClientConfig cfg;
  cfg.dead_after_timeouts = 1000;
  XhandClient client(std::make_unique<TickingTransport>(&emu, &clock), cfg, clock.clock());
  EmulatorFaults f;
  f.corrupt = 0.3;
  f.truncate = 0.2;
  f.garbage = 0.3;
  f.drop = 0.1;
  emu.setFaults(f);
  int ok = 0;
  for (int i = 0; i < 300; ++i) {
    const auto s = client.exchange(HandCommand{});
    if (s) {
      ++ok;
      for (const auto& j : s->joints) ASSERT_EQ(j.temperature, 35) << "a corrupted reply got through";
    }
  }
  const auto& st = client.stats();
  EXPECT_GT(ok, 50);
  EXPECT_LT(ok, 250);
  EXPECT_GT(st.parser.crc_errors, 10u);
  EXPECT_GT(st.parser.truncated, 10u);
  EXPECT_GT(st.parser.garbage_bytes, 100u);
  EXPECT_EQ(st.replies + st.timeouts, st.sent) << "every request gets a reply or a counted timeout";
}

TEST(XhandClient, ReconnectsWithBackoffAfterTheDeviceVanishes) {
  Emulator emu(xhandHand(), 0);
  FakeClock clock;
  ClientConfig cfg;
  cfg.backoff_initial = 0.2;
  cfg.backoff_max = 1.0;
  auto owned = std::make_unique<TickingTransport>(&emu, &clock);
  TickingTransport* t = owned.get();
  t->fail_opens = 3;
  XhandClient client(std::move(owned), cfg, clock.clock());
  std::vector<double> attempts;
  for (int i = 0; i < 200 && !client.stats().connected; ++i) {
    const int before = t->open_attempts;
    client.exchange(HandCommand{});
    if (t->open_attempts != before) attempts.push_back(clock.t);
    clock.t += 0.05;
  }
  ASSERT_TRUE(client.stats().connected);
  ASSERT_EQ(attempts.size(), 4u);
  EXPECT_NEAR(attempts[1] - attempts[0], 0.2, 0.051);
  EXPECT_NEAR(attempts[2] - attempts[1], 0.4, 0.051);
  EXPECT_NEAR(attempts[3] - attempts[2], 0.8, 0.051);
  EXPECT_NE(client.stats().last_error.find("/dev/ttyTEST"), std::string::npos);
  // vanishes mid-run: the next exchange fails, the one after the backoff reconnects
  t->vanish = true;
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  EXPECT_FALSE(client.stats().connected);
  EXPECT_EQ(client.stats().disconnects, 1u);
  t->vanish = false;
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value()) << "still backing off";
  clock.t += 0.25;
  EXPECT_TRUE(client.exchange(HandCommand{}).has_value());
  EXPECT_EQ(client.stats().connects, 2u);
}

TEST(XhandClient, AHandThatStopsAnsweringIsDroppedAndRetriedWithGrowingBackoff) {
  Emulator emu(xhandHand(), 0);
  FakeClock clock;
  ClientConfig cfg;
  cfg.dead_after_timeouts = 3;
  cfg.backoff_initial = 0.2;
  cfg.backoff_max = 10.0;
  auto owned = std::make_unique<TickingTransport>(&emu, &clock);
  TickingTransport* t = owned.get();
  XhandClient client(std::move(owned), cfg, clock.clock());
  ASSERT_TRUE(client.exchange(HandCommand{}).has_value());
  EXPECT_TRUE(client.stats().connected);
  EmulatorFaults mute;
  mute.mute = true;
  emu.setFaults(mute);
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  EXPECT_FALSE(client.stats().connected) << "3 silent cycles: the hand is gone";
  EXPECT_EQ(client.stats().disconnects, 1u);
  EXPECT_NE(client.stats().last_error.find("no reply from hand 0"), std::string::npos) << client.stats().last_error;
  // while it stays silent, each reopen is followed by silence and a longer wait
  std::vector<double> opens;
  for (int i = 0; i < 400; ++i) {
    const int before = t->open_attempts;
    client.exchange(HandCommand{});
    if (t->open_attempts != before) opens.push_back(clock.t);
    clock.t += 0.05;
  }
  ASSERT_GE(opens.size(), 3u);
  EXPECT_GT(opens[2] - opens[1], opens[1] - opens[0]);
  EXPECT_FALSE(client.stats().connected);
  emu.setFaults(EmulatorFaults{});
  bool back = false;
  for (int i = 0; i < 400 && !back; ++i) {
    back = client.exchange(HandCommand{}).has_value();
    clock.t += 0.05;
  }
  EXPECT_TRUE(back);
  EXPECT_TRUE(client.stats().connected);
  EXPECT_EQ(client.stats().connects, 2u) << "connects count opens that a hand answered";
}

TEST(XhandBridge, ReadingsCarryFingertipsByForwardKinematicsAndCommandsMoveTheHand) {
  Emulator emu(xhandHand(), 0);
  BridgeConfig cfg;
  XhandBridge bridge(xhandHand(), std::make_unique<DirectTransport>(&emu), cfg);
  auto r = bridge.cycle();
  ASSERT_TRUE(r.has_value()) << bridge.client().stats().last_error << bridge.lastRejection();
  UrdfKinematics fk(xhandHand().urdf_path);
  std::map<std::string, double> q;
  for (int j = 0; j < kJoints; ++j) q[kJointNames[j]] = r->positions[j];
  for (int k = 0; k < kFingertips; ++k) {
    const Eigen::Vector3d p = fk.linkPose(xhandHand().fingertips[k], xhandHand().hand_frame, q).translation();
    EXPECT_NEAR((r->fingertips.segment<3>(3 * k) - p).norm(), 0.0, 1e-12);
  }
  // the emulated hand moves toward the targets under a fresh command stream
  auto a = actionOf(0.0);
  Joints target;
  std::string why;
  ASSERT_TRUE(CommandMapper(bridge.model().limits).map(a, &target, &why));
  const double start = std::abs(emu.jointPositions()[4] - target[4]);
  for (int i = 0; i < 40; ++i) {
    ASSERT_TRUE(bridge.command(a, &why)) << why;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // the emulator runs in wall time
    r = bridge.cycle();
  }
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(emu.stats().last_mode, kModePosition);
  const double end = std::abs(emu.jointPositions()[4] - target[4]);
  EXPECT_GT(start, 0.5);
  EXPECT_LT(end, 0.1 * start) << "index_1 toward its mid-range target";
  for (int j = 0; j < kJoints; ++j) EXPECT_NEAR(r->action[j], 0.0, 1e-12);
  bridge.setEstop(true);
  bridge.cycle();
  EXPECT_EQ(emu.stats().last_mode, kModePowerless);
}

TEST(XhandBridge, ErrorWordsAreReportedAndRejectedReadingsNotPublished) {
  Emulator emu(xhandHand(), 0);
  XhandBridge bridge(xhandHand(), std::make_unique<DirectTransport>(&emu), BridgeConfig{});
  EmulatorFaults f;
  f.error_joint = 0x0004;
  emu.setFaults(f);
  auto r = bridge.cycle();
  ASSERT_TRUE(r.has_value());
  EXPECT_TRUE(r->error_words);
  f.temperature = 0;
  f.error_joint = 0;
  emu.setFaults(f);
  // a cold hand (0 degC) is not mistaken for a zero-filled record: its raw positions are not 0
  EXPECT_TRUE(bridge.cycle().has_value()) << bridge.lastRejection();
}

// ---------------------------------------------------------------- exact values, timing

TEST(XhandFormat, RefusalsPrintTheValueAsGiven) {
  EXPECT_EQ(exact(-1.00000001), "-1.00000001");
  EXPECT_EQ(exact(0.1), "0.1");
  EXPECT_EQ(exact(20.0), "20");
  EXPECT_EQ(exact(1.000000002), "1.000000002") << "9 digits alone would print 1";
  EXPECT_EQ(std::stod(exact(0.1 + 0.2)), 0.1 + 0.2);
  EXPECT_EQ(exactFloat(2.1f), "2.0999999");
  const XhandModel m = XhandModel::load(xhandHand());
  CommandMapper map(m.limits);
  Joints t;
  std::string why;
  auto a = actionOf(0.0);
  a[2] = -1.00000001;
  EXPECT_FALSE(map.map(a, &t, &why));
  EXPECT_NE(why.find("action[2] (thumb_rota2) is -1.00000001, outside [-1, 1]"), std::string::npos) << why;
  a[2] = 1e300;
  EXPECT_FALSE(map.map(a, &t, &why));
  EXPECT_NE(why.find("is 1e+300"), std::string::npos) << why;
}

TEST(XhandTiming, TheRateRangeFollowsTheWireTimeAtTheBaudRate) {
  SerialTransport serial({"/dev/ttyUSB0", 3000000, false});
  const double wire = minRoundTrip(serial);
  EXPECT_NEAR(wire, (249 + 2217) * 10 / 3e6, 1e-12) << "8.22 ms: command and state frame, 10 bits a byte";
  EXPECT_NEAR(serial.wireSeconds(2217), 7.39e-3, 1e-5);
  EXPECT_NEAR(maxRate(wire), 91.24, 0.01);
  EXPECT_DOUBLE_EQ(defaultReplyTimeout(10, wire), 0.05) << "the vendor's 50 ms";
  EXPECT_DOUBLE_EQ(defaultReplyTimeout(20, wire), 0.0375);
  EXPECT_DOUBLE_EQ(defaultReplyTimeout(50, wire), 0.015);
  for (double rate : {0.5, 1.0, 10.0, 20.0, 50.0, 90.0}) {
    EXPECT_EQ(checkTiming(rate, defaultReplyTimeout(rate, wire), serial), "") << rate << " Hz";
  }
  const std::string fast = checkTiming(1000, defaultReplyTimeout(1000, wire), serial);
  EXPECT_NE(fast.find("~rate 1000 Hz cannot run on serial /dev/ttyUSB0 at 3000000 baud"), std::string::npos) << fast;
  EXPECT_NE(fast.find("8.22 ms on the wire"), std::string::npos) << fast;
  EXPECT_NE(fast.find("at most 91.24 Hz"), std::string::npos) << fast;
  EXPECT_NE(checkTiming(20, 0.05, serial).find("shorter than the control period 1/~rate = 0.05 s"), std::string::npos);
  EXPECT_NE(checkTiming(20, 0.005, serial).find("no reply could ever arrive in time"), std::string::npos);
  EXPECT_NE(checkTiming(20, -1.00000001, serial).find("got -1.00000001"), std::string::npos);
  EXPECT_NE(checkTiming(std::numeric_limits<double>::quiet_NaN(), 0.01, serial), "");
  // a slow line: the default reply timeout grows to the wire time, and the range shrinks
  SerialTransport slow({"/dev/ttyUSB0", 115200, false});
  const double slow_wire = minRoundTrip(slow);
  EXPECT_NEAR(slow_wire, 0.214, 0.001);
  EXPECT_DOUBLE_EQ(defaultReplyTimeout(2, slow_wire), slow_wire);
  EXPECT_EQ(checkTiming(2, defaultReplyTimeout(2, slow_wire), slow), "");
  EXPECT_NE(checkTiming(10, defaultReplyTimeout(10, slow_wire), slow), "");
  // CAN at 1 Mbit/s: 353 frames a cycle, about 39 ms: 10 Hz runs, 20 Hz cannot
  auto bus = std::make_shared<InProcessCanBus>();
  CanTransport can(bus->endpoint(kCanIdToHost), kCanIdToHand);
  const double can_wire = minRoundTrip(can);
  EXPECT_NEAR(can_wire, 0.03916, 0.0001);
  EXPECT_EQ(checkTiming(10, defaultReplyTimeout(10, can_wire), can), "");
  EXPECT_NE(checkTiming(20, defaultReplyTimeout(20, can_wire), can).find("cannot run"), std::string::npos);
}

TEST(XhandClient, ReplyTimeoutsKeepSubMillisecondPrecision) {
  Emulator emu(xhandHand(), 0);
  FakeClock clock;
  ClientConfig cfg;
  cfg.reply_timeout = 0.0075;
  cfg.dead_after_timeouts = 100;
  XhandClient client(std::make_unique<TickingTransport>(&emu, &clock), cfg, clock.clock());
  ASSERT_TRUE(client.exchange(HandCommand{}).has_value());
  EmulatorFaults mute;
  mute.mute = true;
  emu.setFaults(mute);
  const double t0 = clock.t;
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  EXPECT_NEAR(clock.t - t0, 0.0075, 1.5e-6) << "waited 7.5 ms, not 7 or 8";
  EXPECT_NE(client.stats().last_failure.find("no reply from hand 0 within 7.5 ms on direct"), std::string::npos)
      << client.stats().last_failure;
  EXPECT_THROW(XhandClient(std::make_unique<TickingTransport>(&emu, &clock),
                           ClientConfig{0, std::numeric_limits<double>::quiet_NaN()}, clock.clock()),
               Error);
}

TEST(XhandEmulator, CountsTargetsNoBridgeMaySend) {
  Emulator emu(xhandHand(), 0);
  HandCommand c;
  c.joints[0].position = std::numeric_limits<float>::quiet_NaN();
  c.joints[1].position = 5.0f;
  c.joints[2].position = 1.745f;  // thumb_rota2's upper limit, as a float: allowed
  const auto bytes = encodeFrame(commandFrame(0, c));
  emu.receive(bytes.data(), bytes.size());
  EXPECT_EQ(emu.stats().bad_targets, 2u);
}

// ---------------------------------------------------------------- the bridge's diagnostics

namespace {

struct BridgeRig {
  Emulator emu{xhandHand(), 0};
  FakeClock clock;
  std::unique_ptr<XhandBridge> bridge;
  explicit BridgeRig(int error_after_cycles = 5, double stale_after = 1.0) {
    BridgeConfig cfg;
    cfg.error_after_cycles = error_after_cycles;
    cfg.stale_after = stale_after;
    cfg.client.reply_timeout = 0.03;
    cfg.client.backoff_initial = 0.1;
    cfg.client.backoff_max = 0.2;
    bridge = std::make_unique<XhandBridge>(xhandHand(), std::make_unique<TickingTransport>(&emu, &clock), cfg,
                                           clock.clock());
  }
  bool cycle() {
    const bool ok = bridge->cycle().has_value();
    clock.t += 0.05;
    return ok;
  }
  void faults(const std::function<void(EmulatorFaults&)>& f) {
    EmulatorFaults x;
    f(x);
    emu.setFaults(x);
  }
  HealthReport link() {
    HealthReport r = bridge->linkReport();
    EXPECT_FALSE(r.message.empty());
    return r;
  }
  HealthReport joints() {
    HealthReport r = bridge->jointsReport(70.0);
    EXPECT_FALSE(r.message.empty());
    return r;
  }
};

std::string valueOf(const HealthReport& r, const std::string& key) {
  for (const auto& kv : r.values) {
    if (kv.first == key) return kv.second;
  }
  return "<missing " + key + ">";
}

}  // namespace

TEST(XhandBridgeHealth, RefusedReadingsWarnThenErrorAndClearWhenReadingsAreAccepted) {
  struct Case {
    const char* name;
    std::function<void(EmulatorFaults&)> fault;
    const char* reason;
  };
  const std::vector<Case> cases = {
      {"all-zero frame", [](EmulatorFaults& f) { f.zero_state = true; }, "reading refused: zero-filled reading"},
      {"NaN position", [](EmulatorFaults& f) { f.nan_joint = 7; }, "reading refused: joint mid_2 position is not finite"},
      {"out of range", [](EmulatorFaults& f) { f.position_offset = 3.0; }, "rad is outside ["},
  };
  BridgeRig rig(5, 1.0);
  EXPECT_EQ(rig.link().level, Health::kStale) << "before the first cycle";
  ASSERT_TRUE(rig.cycle()) << rig.bridge->lastFailure();
  HealthReport r = rig.link();
  EXPECT_EQ(r.level, Health::kOk) << r.message;
  EXPECT_NE(r.message.find("readings accepted"), std::string::npos) << r.message;
  EXPECT_EQ(rig.joints().level, Health::kOk);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    rig.faults(c.fault);
    EXPECT_FALSE(rig.cycle());
    r = rig.link();
    EXPECT_EQ(r.level, Health::kWarn) << r.message;
    EXPECT_NE(r.message.find("1 cycle without an accepted reading: "), std::string::npos) << r.message;
    EXPECT_NE(r.message.find(c.reason), std::string::npos) << r.message;
    for (int i = 0; i < 3; ++i) EXPECT_FALSE(rig.cycle());
    EXPECT_EQ(rig.link().level, Health::kWarn) << "4 of 5 cycles";
    EXPECT_EQ(rig.joints().level, Health::kOk) << "the last reading is 0.25 s old, within stale_after";
    EXPECT_FALSE(rig.cycle());
    r = rig.link();
    EXPECT_EQ(r.level, Health::kError) << r.message;
    EXPECT_NE(r.message.find("no accepted reading in 5 cycles (for 0.3 s): "), std::string::npos) << r.message;
    EXPECT_NE(r.message.find(c.reason), std::string::npos) << r.message;
    EXPECT_EQ(valueOf(r, "connected"), "True") << "the hand answers; its readings are what is wrong";
    for (int i = 0; i < 20; ++i) EXPECT_FALSE(rig.cycle());
    r = rig.joints();
    EXPECT_EQ(r.level, Health::kStale) << r.message;
    EXPECT_NE(r.message.find("no valid reading for 1.3 s"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find(c.reason), std::string::npos) << r.message;
    EXPECT_EQ(valueOf(r, "thumb_bend_temperature"), "35") << "a refused reading is never shown as the hand's";
    rig.emu.setFaults(EmulatorFaults{});
    ASSERT_TRUE(rig.cycle()) << rig.bridge->lastFailure();
    r = rig.link();
    EXPECT_EQ(r.level, Health::kWarn) << "the refusals since the last report show once: " << r.message;
    EXPECT_NE(r.message.find("20 refused readings"), std::string::npos) << r.message;
    ASSERT_TRUE(rig.cycle());
    EXPECT_EQ(rig.link().level, Health::kOk);
    EXPECT_EQ(rig.joints().level, Health::kOk);
  }
}

TEST(XhandBridgeHealth, AHandSilentFromStartUpIsNamedWithItsLink) {
  BridgeRig rig(5, 1.0);
  EmulatorFaults mute;
  mute.mute = true;
  rig.emu.setFaults(mute);
  for (int i = 0; i < 30; ++i) {
    EXPECT_FALSE(rig.cycle());
    const HealthReport link = rig.link();
    EXPECT_EQ(link.level, Health::kError) << link.message;
    EXPECT_EQ(link.message.rfind("no reply from hand 0 since start-up (", 0), 0u) << link.message;
    EXPECT_NE(link.message.find(" on direct"), std::string::npos) << "names the link: " << link.message;
    const HealthReport joints = rig.joints();
    EXPECT_EQ(joints.level, Health::kStale);
    EXPECT_NE(joints.message.find("no valid reading since start-up"), std::string::npos) << joints.message;
  }
  rig.emu.setFaults(EmulatorFaults{});
  bool back = false;
  for (int i = 0; i < 40 && !back; ++i) back = rig.cycle();
  ASSERT_TRUE(back) << rig.bridge->lastFailure();
  rig.link();  // the timeouts since the last report
  EXPECT_EQ(rig.link().level, Health::kOk);
}

TEST(XhandBridgeHealth, DisconnectedIsAnErrorWithTheReasonAndTheJointsGoStale) {
  BridgeRig rig(5, 0.5);
  ASSERT_TRUE(rig.cycle());
  EmulatorFaults mute;
  mute.mute = true;
  rig.emu.setFaults(mute);
  for (int i = 0; i < 12; ++i) rig.cycle();
  const HealthReport link = rig.link();
  EXPECT_EQ(link.level, Health::kError);
  EXPECT_EQ(link.message.rfind("disconnected for ", 0), 0u) << link.message;
  EXPECT_NE(link.message.find("no reply from hand 0"), std::string::npos) << link.message;
  const HealthReport joints = rig.joints();
  EXPECT_EQ(joints.level, Health::kStale) << "not the last temperatures as OK: " << joints.message;
}

TEST(XhandBridgeHealth, AfterErrorAfterCyclesTheOldPositionIsNoHoldTarget) {
  BridgeRig rig(5, 1.0);
  ASSERT_TRUE(rig.cycle());
  ASSERT_TRUE(rig.bridge->command(actionOf(0.3), nullptr));
  ASSERT_TRUE(rig.cycle());
  rig.faults([](EmulatorFaults& f) { f.zero_state = true; });
  for (int i = 0; i < 5; ++i) rig.cycle();
  rig.clock.t += 0.6;  // commands stopped: the watchdog wants to hold
  rig.cycle();
  EXPECT_EQ(rig.bridge->controller().state(), ControlState::kPowerless)
      << "no reading for 5 cycles: nothing to latch, so powerless rather than a stale hold";
  EXPECT_EQ(rig.emu.stats().bad_targets, 0u);
}

// ---------------------------------------------------------------- pty

TEST(XhandSerial, MissingDeviceIsNamed) {
  SerialTransport t({"/dev/ttyNOPE9", 3000000, false});
  try {
    t.open();
    FAIL();
  } catch (const TransportError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/ttyNOPE9"), std::string::npos) << e.what();
  }
}

TEST(XhandSerial, EmulatorOnAPtyUnplugAndReplug) {
  Emulator emu(xhandHand(), 0);
  const std::string link = "/tmp/modex_test_xhand_" + std::to_string(::getpid());
  PtyDevice pty(link);
  pty.open();
  std::atomic<bool> stop{false};
  std::mutex m;
  std::thread server([&] {
    while (!stop) {
      std::unique_lock<std::mutex> lock(m);
      if (!pty.isOpen()) {
        lock.unlock();
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      emu.serve(pty, 5);
    }
  });
  ClientConfig cfg;
  cfg.reply_timeout = 0.2;
  cfg.backoff_initial = 0.01;
  cfg.backoff_max = 0.05;
  XhandClient client(std::make_unique<SerialTransport>(SerialConfig{link, 3000000, false}), cfg, steadyClock());
  EXPECT_TRUE(client.exchange(HandCommand{}).has_value()) << client.stats().last_error;
  EXPECT_EQ(client.stats().version, Emulator::kVersion);
  {
    std::lock_guard<std::mutex> lock(m);
    pty.close();  // unplug
  }
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  EXPECT_FALSE(client.stats().connected);
  EXPECT_FALSE(client.exchange(HandCommand{}).has_value());
  {
    std::lock_guard<std::mutex> lock(m);
    pty.open();  // replug: a new /dev/pts/N behind the same link
  }
  bool back = false;
  for (int i = 0; i < 100 && !back; ++i) {
    back = client.exchange(HandCommand{}).has_value();
    if (!back) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  stop = true;
  server.join();
  EXPECT_TRUE(back) << client.stats().last_error;
  EXPECT_GE(client.stats().connects, 2u);
  EXPECT_NE(client.stats().last_error.find(link), std::string::npos) << client.stats().last_error;
}

// The emulated hand may hold one of the object scenes' objects (xhand_emulator_node
// ~scene): the same 12 joints on the wire, and the object's pose as ground truth.
TEST(XhandEmulator, HoldsAnObjectSceneAndKnowsTheObjectsPose) {
  HandDescription d = loadHand("xhand");
  Emulator plain(d, 0);
  Eigen::Isometry3d T;
  EXPECT_FALSE(plain.objectPose(&T));
  d.mjcf_path = objectScenePath("cube");
  Emulator holding(d, 0);
  EXPECT_EQ(holding.jointPositions().size(), 12u);
  ASSERT_TRUE(holding.objectPose(&T));
  // the cube starts above the palm of the upturned hand, against its half-closed fingers
  // (models/xhand/scene_cube.xml: world y along the fingers, z up)
  EXPECT_GT(T.translation().z(), 0.01);
  EXPECT_NEAR(T.translation().y(), 0.0915, 0.005);
}

// rostest for xhand_bridge_node against xhand_emulator_node on a pty: the
// hand interface as the explorer and planner use it, faults seen in the
// diagnostics (refused readings, a silent hand, unplug), watchdog and e-stop,
// the default reply timeout at 20 and 50 Hz, parameters refused at start (the
// node run as a child process), and generated commands and service calls.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <signal.h>
#include <std_msgs/String.h>
#include <std_msgs/UInt64.h>
#include <std_srvs/SetBool.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <random>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/core/hand_description.h"
#include "modex/core/urdf_kinematics.h"
#include "modex/xhand/bridge.h"

namespace {

struct Watch {
  std::mutex m;
  modex::HandState state;
  int states = 0;
  sensor_msgs::JointState truth;
  std::string mode;
  std::map<std::string, diagnostic_msgs::DiagnosticStatus> diag;  // the /hand bridge's, by task: link, joints, control
  std::map<std::string, diagnostic_msgs::DiagnosticStatus> all;   // every status, by full name ("silent/xhand_bridge: link")
  int diag_updates = 0;
  int states50 = 0;
  std::uint64_t bad_targets = 0;
  bool have_bad_targets = false;
  ros::Subscriber subs[6];

  Watch() {
    ros::NodeHandle nh;
    subs[0] = nh.subscribe<modex::HandState>("/hand/state", 50, [this](const modex::HandState::ConstPtr& s) {
      std::lock_guard<std::mutex> l(m);
      state = *s;
      ++states;
    });
    subs[1] = nh.subscribe<sensor_msgs::JointState>("/hand/xhand_emulator/joint_states", 10,
                                                    [this](const sensor_msgs::JointState::ConstPtr& s) {
                                                      std::lock_guard<std::mutex> l(m);
                                                      truth = *s;
                                                    });
    subs[2] = nh.subscribe<std_msgs::String>("/hand/xhand_emulator/mode", 10, [this](const std_msgs::String::ConstPtr& s) {
      std::lock_guard<std::mutex> l(m);
      mode = s->data;
    });
    subs[3] = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics", 50, [this](const diagnostic_msgs::DiagnosticArray::ConstPtr& a) {
          std::lock_guard<std::mutex> l(m);
          for (const auto& s : a->status) {
            all[s.name] = s;
            const std::string main = "hand/xhand_bridge: ";
            if (s.name.compare(0, main.size(), main) == 0) diag[s.name.substr(main.size())] = s;
          }
          ++diag_updates;
        });
    subs[4] = nh.subscribe<modex::HandState>("/hand50/state", 50, [this](const modex::HandState::ConstPtr&) {
      std::lock_guard<std::mutex> l(m);
      ++states50;
    });
    subs[5] = nh.subscribe<std_msgs::UInt64>("/hand/xhand_emulator/bad_targets", 10,
                                             [this](const std_msgs::UInt64::ConstPtr& b) {
                                               std::lock_guard<std::mutex> l(m);
                                               bad_targets = b->data;
                                               have_bad_targets = true;
                                             });
  }

  int level(const std::string& task) {
    std::lock_guard<std::mutex> l(m);
    auto it = diag.find(task);
    return it == diag.end() ? -1 : static_cast<int>(it->second.level);
  }
  std::string message(const std::string& task) {
    std::lock_guard<std::mutex> l(m);
    return diag[task].message;
  }
  // Another bridge's status by its full name.
  bool other(const std::string& name, diagnostic_msgs::DiagnosticStatus* out) {
    std::lock_guard<std::mutex> l(m);
    auto it = all.find(name);
    if (it == all.end()) return false;
    *out = it->second;
    return true;
  }

  std::string value(const std::string& task, const std::string& key) {
    std::lock_guard<std::mutex> l(m);
    for (const auto& kv : diag[task].values) {
      if (kv.key == key) return kv.value;
    }
    return "";
  }
  double number(const std::string& task, const std::string& key) {
    const std::string v = value(task, key);
    return v.empty() ? -1.0 : std::stod(v);
  }
  int stateCount() {
    std::lock_guard<std::mutex> l(m);
    return states;
  }
};

Watch* watch = nullptr;

// Spins (publishing `tick` each 50 ms if given) until cond() or the timeout.
bool waitUntil(const std::function<bool()>& cond, double timeout, const std::function<void()>& tick = {}) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(timeout);
  while (ros::WallTime::now() < end) {
    if (tick) tick();
    ros::spinOnce();
    if (cond()) return true;
    ros::WallDuration(0.05).sleep();
  }
  return false;
}

ros::Publisher& commandPub() {
  // a deep queue: the generated-command test publishes thousands
  static ros::Publisher pub = ros::NodeHandle().advertise<modex::HandCommand>("/hand/command", 1000);
  return pub;
}

void sendAction(double v) {
  modex::HandCommand c;
  c.action.assign(12, v);
  commandPub().publish(c);
}

void setFault(const std::string& name, double v) { ros::param::set("/hand/xhand_emulator/fault/" + name, v); }
void setFault(const std::string& name, bool v) { ros::param::set("/hand/xhand_emulator/fault/" + name, v); }
void setFault(const std::string& name, int v) { ros::param::set("/hand/xhand_emulator/fault/" + name, v); }

struct ChildResult {
  int exit_status = -1;  // -1: killed or did not exit
  bool timed_out = false;
  std::string output;    // stdout and stderr
};

// xhand_bridge_node (beside this test's binary in devel/lib/modex) run as a
// child process with ROS arguments; its output is collected until it exits
// or `timeout` passes (then it is stopped with SIGINT, SIGKILL if need be).
ChildResult runBridge(const std::vector<std::string>& args, double timeout) {
  char self[4096] = {0};
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  std::string exe = n > 0 ? std::string(self, static_cast<size_t>(n)) : std::string();
  exe = exe.substr(0, exe.rfind('/') + 1) + "xhand_bridge_node";
  std::vector<std::string> all{exe};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(&a[0]);
  argv.push_back(nullptr);
  int fds[2];
  ChildResult r;
  if (::pipe(fds) != 0) return r;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(timeout);
  char buf[4096];
  for (;;) {
    const double left = (end - ros::WallTime::now()).toSec();
    if (left <= 0) {
      r.timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(1000 * left) + 1) <= 0) continue;
    const ssize_t k = ::read(fds[0], buf, sizeof buf);
    if (k <= 0) break;  // the child closed its output: it is exiting
    r.output.append(buf, static_cast<size_t>(k));
  }
  int status = 0;
  if (r.timed_out) {
    ::kill(pid, SIGINT);
    for (int i = 0; i < 50 && ::waitpid(pid, &status, WNOHANG) == 0; ++i) ros::WallDuration(0.1).sleep();
    if (::waitpid(pid, &status, WNOHANG) == 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
  } else {
    ::waitpid(pid, &status, 0);
  }
  ::close(fds[0]);
  if (WIFEXITED(status)) r.exit_status = WEXITSTATUS(status);
  return r;
}

// A bridge refused at start: exit status 1 and the message, well before any device is opened.
void expectRefusedAtStart(const std::string& name, const std::vector<std::string>& params, const std::string& message) {
  std::vector<std::string> args{"__name:=" + name, "_device:=/dev/null/modex_no_device"};
  args.insert(args.end(), params.begin(), params.end());
  const ChildResult r = runBridge(args, 20.0);
  EXPECT_FALSE(r.timed_out) << name << " kept running:\n" << r.output;
  EXPECT_EQ(r.exit_status, 1) << name << ":\n" << r.output;
  EXPECT_NE(r.output.find(message), std::string::npos) << name << " should say '" << message << "':\n" << r.output;
}

bool estop(bool on) {
  std_srvs::SetBool s;
  s.request.data = on;
  ros::ServiceClient c = ros::NodeHandle().serviceClient<std_srvs::SetBool>("/hand/estop");
  EXPECT_TRUE(c.waitForExistence(ros::Duration(20)));
  return c.call(s) && s.response.success;
}

}  // namespace

TEST(XhandBridgeNode, GetInfoDescribesTheXhand) {
  ros::ServiceClient c = ros::NodeHandle().serviceClient<modex::GetHandInfo>("/hand/get_info");
  ASSERT_TRUE(c.waitForExistence(ros::Duration(30)));
  modex::GetHandInfo info;
  ASSERT_TRUE(c.call(info));
  EXPECT_EQ(info.response.name, "xhand");
  EXPECT_EQ(info.response.action_dim, 12);
  EXPECT_EQ(info.response.state_dim, 15);
  ASSERT_EQ(info.response.joint_names.size(), 12u);
  EXPECT_EQ(info.response.joint_names[3], "index_bend");
  EXPECT_NEAR(info.response.timestep, 1.0 / (20 * 50), 1e-12) << "20 Hz, 50 sequential skip frames";
}

TEST(XhandBridgeNode, StateArrivesWithFiniteFingertipsMatchingForwardKinematics) {
  ASSERT_TRUE(waitUntil([] { return watch->stateCount() >= 5; }, 30.0)) << "no state from the bridge";
  modex::HandState s;
  {
    std::lock_guard<std::mutex> l(watch->m);
    s = watch->state;
  }
  EXPECT_EQ(s.hand, "xhand");
  EXPECT_EQ(s.header.frame_id, "right_hand_link");
  ASSERT_EQ(s.fingertips.size(), 5u);
  ASSERT_EQ(s.joint_positions.size(), 12u);
  const modex::HandDescription d = modex::loadHand("xhand");
  modex::UrdfKinematics fk(d.urdf_path);
  std::map<std::string, double> q;
  for (size_t j = 0; j < 12; ++j) {
    ASSERT_TRUE(std::isfinite(s.joint_positions[j]));
    q[s.joint_names[j]] = s.joint_positions[j];
  }
  for (size_t k = 0; k < 5; ++k) {
    const auto& p = s.fingertips[k];
    ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    const Eigen::Vector3d e = fk.linkPose(d.fingertips[k], d.hand_frame, q).translation();
    EXPECT_NEAR(p.x, e.x(), 1e-9);
    EXPECT_NEAR(p.y, e.y(), 1e-9);
    EXPECT_NEAR(p.z, e.z(), 1e-9);
  }
  EXPECT_GT(std::abs(s.fingertips[1].z), 0.05) << "a real fingertip, not a zero-filled one";
}

TEST(XhandBridgeNode, CommandMovesTheEmulatedJointsToTheTargets) {
  const auto model = modex::xhand::XhandModel::load(modex::loadHand("xhand"));
  const double a = 0.2;
  auto err = [&] {
    std::lock_guard<std::mutex> l(watch->m);
    if (watch->truth.position.size() != 12u) return 1e9;
    double worst = 0;
    for (size_t j = 0; j < 12; ++j) {
      const double target = model.limits[j].lower + 0.5 * (a + 1.0) * (model.limits[j].upper - model.limits[j].lower);
      worst = std::max(worst, std::abs(watch->truth.position[j] - target));
    }
    return worst;
  };
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  const double before = err();
  EXPECT_TRUE(waitUntil([&] { return err() < 0.05; }, 10.0, [&] { sendAction(a); }))
      << "worst joint error " << err() << " rad (before: " << before << ")";
  EXPECT_TRUE(waitUntil([] { return watch->mode == "position"; }, 2.0, [&] { sendAction(a); }));
  // the bridge reports what the emulator has
  std::lock_guard<std::mutex> l(watch->m);
  for (size_t j = 0; j < 12; ++j) EXPECT_NEAR(watch->state.joint_positions[j], watch->truth.position[j], 0.05);
  for (double v : watch->state.action) EXPECT_NEAR(v, a, 1e-6);
}

TEST(XhandBridgeNode, WatchdogHoldsThenGoesPowerlessWhenCommandsStop) {
  sendAction(0.0);
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "state") == "hold"; }, 3.0));
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "state") == "powerless"; }, 3.0));
  EXPECT_TRUE(waitUntil([] { return watch->mode == "powerless"; }, 2.0));
}

TEST(XhandBridgeNode, BadCommandsAreRefusedAndCounted) {
  const double before = watch->number("control", "refused_commands");
  modex::HandCommand c;
  c.action.assign(12, 0.0);
  c.action[5] = std::numeric_limits<double>::quiet_NaN();
  commandPub().publish(c);
  c.action[5] = 1.5;
  commandPub().publish(c);
  c.action.assign(3, 0.0);
  commandPub().publish(c);
  EXPECT_TRUE(waitUntil([&] { return watch->number("control", "refused_commands") >= before + 3; }, 3.0))
      << watch->number("control", "refused_commands");
  EXPECT_NE(watch->value("control", "last_refusal").find("values"), std::string::npos);
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless") << "nothing refused reached the hand";
}

TEST(XhandBridgeNode, GarbageAndCrcFaultsAreCountedAndDoNotCrash) {
  setFault("corrupt", 0.3);
  setFault("garbage", 0.3);
  setFault("truncate", 0.2);
  const int before = watch->stateCount();
  // valid replies keep coming between the bad ones (about 20 in 3 s at the hand's rate; at most
  // 20 s on a loaded machine)
  EXPECT_TRUE(waitUntil([&] { return watch->stateCount() - before > 10; }, 20.0))
      << watch->stateCount() - before << " states while the link was faulty";
  EXPECT_TRUE(waitUntil([] {
    return watch->number("link", "crc_errors") > 0 && watch->number("link", "garbage_bytes") > 0 &&
           watch->number("link", "truncated_frames") > 0;
  }, 5.0)) << "crc " << watch->value("link", "crc_errors") << " garbage " << watch->value("link", "garbage_bytes")
           << " truncated " << watch->value("link", "truncated_frames");
  setFault("corrupt", 0.0);
  setFault("garbage", 0.0);
  setFault("truncate", 0.0);
  {
    std::lock_guard<std::mutex> l(watch->m);
    for (const auto& p : watch->state.fingertips) EXPECT_TRUE(std::isfinite(p.x + p.y + p.z));
  }
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "True"; }, 5.0));
}

TEST(XhandBridgeNode, ErrorWordsAndTemperaturesAreReported) {
  auto level = [](const std::string& task) {
    std::lock_guard<std::mutex> l(watch->m);
    return static_cast<int>(watch->diag[task].level);
  };
  ros::param::set("/hand/xhand_emulator/fault/error_joint", 4);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::ERROR; }, 5.0));
  EXPECT_NE(watch->value("joints", "error_words").find("joint 0x0004"), std::string::npos)
      << watch->value("joints", "error_words");
  ros::param::set("/hand/xhand_emulator/fault/error_joint", 0);
  setFault("temperature", 85.0);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::WARN; }, 5.0));
  EXPECT_EQ(watch->number("joints", "max_temperature"), 85);
  setFault("temperature", 35.0);
  EXPECT_TRUE(waitUntil([&] { return level("joints") == diagnostic_msgs::DiagnosticStatus::OK; }, 5.0));
}

TEST(XhandBridgeNode, AHandThatStopsAnsweringTimesOutAndIsReconnected) {
  const double timeouts = watch->number("link", "timeouts");
  setFault("mute", true);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "False"; }, 5.0));
  EXPECT_GE(watch->number("link", "timeouts"), timeouts + 5);
  EXPECT_NE(watch->value("link", "last_error").find("no reply from hand 3"), std::string::npos)
      << watch->value("link", "last_error");
  setFault("mute", false);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "True"; }, 10.0));
}

TEST(XhandBridgeNode, UnplugIsReportedAndTheBridgeReconnects) {
  const double connects = watch->number("link", "connects");
  ASSERT_GE(connects, 1);
  setFault("unplugged", true);
  EXPECT_TRUE(waitUntil([] { return watch->value("link", "connected") == "False"; }, 5.0));
  {
    std::lock_guard<std::mutex> l(watch->m);
    EXPECT_EQ(watch->diag["link"].level, diagnostic_msgs::DiagnosticStatus::ERROR);
  }
  const int during = watch->stateCount();
  ros::WallDuration(1.0).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->stateCount(), during) << "no state while the hand is gone";
  EXPECT_TRUE(waitUntil([] { return watch->level("joints") == diagnostic_msgs::DiagnosticStatus::STALE; }, 3.0))
      << "the last temperatures are not shown as OK while the hand is gone: " << watch->message("joints");
  EXPECT_NE(watch->message("link").find("disconnected for"), std::string::npos) << watch->message("link");
  setFault("unplugged", false);
  EXPECT_TRUE(waitUntil([&] { return watch->value("link", "connected") == "True"; }, 10.0));
  EXPECT_GE(watch->number("link", "connects"), connects + 1);
  EXPECT_TRUE(waitUntil([&] { return watch->stateCount() > during + 5; }, 5.0)) << "state resumes";
}

TEST(XhandBridgeNode, EstopLatchesPowerlessUntilReleasedAndCommanded) {
  auto streaming = [] { sendAction(-0.2); };
  ASSERT_TRUE(waitUntil([] { return watch->mode == "position"; }, 5.0, streaming));
  ASSERT_TRUE(estop(true));
  EXPECT_TRUE(waitUntil([] { return watch->mode == "powerless"; }, 3.0, streaming)) << "commands keep flowing";
  EXPECT_TRUE(waitUntil([] { return watch->value("control", "estop") == "True"; }, 3.0, streaming));
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless");
  ASSERT_TRUE(estop(false));
  ros::WallDuration(0.5).sleep();
  ros::spinOnce();
  EXPECT_EQ(watch->mode, "powerless") << "release alone does not move the hand";
  EXPECT_TRUE(waitUntil([] { return watch->mode == "position"; }, 3.0, streaming));
}

// The emulator answers with intact, CRC-valid frames whose readings must be
// refused; the link degrades (WARN, then ERROR after ~error_after_cycles = 20
// cycles, 1 s at 20 Hz), the joints report goes STALE (~stale_after 0.5 s),
// no state is published, and all is OK again once readings are accepted.
TEST(XhandBridgeNode, RefusedReadingsDegradeTheLinkAndTheJointsGoStale) {
  using diagnostic_msgs::DiagnosticStatus;
  struct Case {
    const char* fault;
    std::function<void(bool)> set;
    const char* reason;
  };
  const std::vector<Case> cases = {
      {"zero_state", [](bool on) { setFault("zero_state", on); }, "zero-filled reading"},
      {"nan_joint", [](bool on) { setFault("nan_joint", on ? 7 : -1); }, "joint mid_2 position is not finite"},
      {"position_offset", [](bool on) { setFault("position_offset", on ? 3.0 : 0.0); }, "rad is outside ["},
  };
  ASSERT_TRUE(waitUntil([] { return watch->level("link") == DiagnosticStatus::OK; }, 10.0)) << watch->message("link");
  for (const Case& c : cases) {
    SCOPED_TRACE(c.fault);
    c.set(true);
    EXPECT_TRUE(waitUntil([&] { return watch->level("link") == DiagnosticStatus::WARN &&
                                       watch->message("link").find(c.reason) != std::string::npos; }, 5.0))
        << watch->message("link");
    EXPECT_TRUE(waitUntil([&] { return watch->level("link") == DiagnosticStatus::ERROR; }, 5.0))
        << watch->message("link");
    EXPECT_NE(watch->message("link").find("no accepted reading in"), std::string::npos) << watch->message("link");
    EXPECT_NE(watch->message("link").find(c.reason), std::string::npos) << watch->message("link");
    EXPECT_TRUE(waitUntil([] { return watch->level("joints") == DiagnosticStatus::STALE; }, 3.0))
        << watch->message("joints");
    EXPECT_NE(watch->message("joints").find(c.reason), std::string::npos) << watch->message("joints");
    const int during = watch->stateCount();
    ros::WallDuration(0.5).sleep();
    ros::spinOnce();
    EXPECT_EQ(watch->stateCount(), during) << "no state from refused readings";
    c.set(false);
    EXPECT_TRUE(waitUntil([] { return watch->level("link") == DiagnosticStatus::OK; }, 5.0)) << watch->message("link");
    EXPECT_TRUE(waitUntil([] { return watch->level("joints") == DiagnosticStatus::OK; }, 5.0))
        << watch->message("joints");
    EXPECT_GT(watch->stateCount(), during);
  }
}

// hand50: a bridge at 50 Hz (the vendor's cycle) with no ~reply_timeout
// given; the main bridge runs at 20 Hz without one too. Both start and serve.
TEST(XhandBridgeNode, TheDefaultReplyTimeoutStartsAt20And50Hz) {
  ros::ServiceClient c = ros::NodeHandle().serviceClient<modex::GetHandInfo>("/hand50/get_info");
  ASSERT_TRUE(c.waitForExistence(ros::Duration(30)));
  modex::GetHandInfo info;
  ASSERT_TRUE(c.call(info));
  EXPECT_NEAR(info.response.timestep, 1.0 / (50 * 50), 1e-12) << "50 Hz, 50 sequential skip frames";
  int before = 0;
  {
    std::lock_guard<std::mutex> l(watch->m);
    before = watch->states50;
  }
  EXPECT_TRUE(waitUntil([&] {
    std::lock_guard<std::mutex> l(watch->m);
    return watch->states50 > before + 20;
  }, 10.0)) << "states from the 50 Hz bridge";
  diagnostic_msgs::DiagnosticStatus link;
  EXPECT_TRUE(waitUntil([&] { return watch->other("hand50/xhand_bridge: link", &link) && link.level == 0; }, 10.0))
      << link.message;
  EXPECT_TRUE(waitUntil([] { return watch->stateCount() > 0; }, 10.0)) << "the 20 Hz bridge";
}

// silent: an emulator mute from start-up; its bridge says so, naming the hand and the pty.
TEST(XhandBridgeNode, AHandSilentFromStartUpIsReportedWithAReason) {
  diagnostic_msgs::DiagnosticStatus link, joints;
  // the first reports may come before the emulator made its pty (then: the missing device, named)
  ASSERT_TRUE(waitUntil([&] {
    return watch->other("silent/xhand_bridge: link", &link) && link.message.find("/dev/pts/") != std::string::npos;
  }, 20.0)) << link.message;
  for (int i = 0; i < 10; ++i) {  // over 2 s of reports
    ros::WallDuration(0.2).sleep();
    ros::spinOnce();
    ASSERT_TRUE(watch->other("silent/xhand_bridge: link", &link));
    EXPECT_EQ(link.level, diagnostic_msgs::DiagnosticStatus::ERROR);
    EXPECT_EQ(link.message.rfind("no reply from hand 0 since start-up (", 0), 0u) << link.message;
    EXPECT_NE(link.message.find("/dev/pts/"), std::string::npos) << "names the pty: " << link.message;
    ASSERT_TRUE(watch->other("silent/xhand_bridge: joints", &joints));
    EXPECT_EQ(joints.level, diagnostic_msgs::DiagnosticStatus::STALE);
    EXPECT_NE(joints.message.find("no valid reading since start-up"), std::string::npos) << joints.message;
  }
}

TEST(XhandBridgeNode, ParametersThatCannotWorkAreRefusedAtStart) {
  expectRefusedAtStart("refuse_rate", {"_rate:=1000"}, "~rate 1000 Hz cannot run on serial");
  expectRefusedAtStart("refuse_rate_why", {"_rate:=1000"}, "8.22 ms on the wire");
  expectRefusedAtStart("refuse_fast", {"_rate:=fast"}, "parameter ~rate is a string 'fast'; expected a number");
  expectRefusedAtStart("refuse_id", {"_hand_id:=2.5"},
                       "parameter ~hand_id is a floating-point number 2.5; expected an integer");
  expectRefusedAtStart("refuse_rs485", {"_rs485:=1"}, "parameter ~rs485 is an integer 1; expected a boolean");
  expectRefusedAtStart("refuse_timeout", {"_reply_timeout:=-1.00000001"},
                       "~reply_timeout must be a finite number of seconds > 0, got -1.00000001");
  expectRefusedAtStart("refuse_watchdog", {"_watchdog_timeout:=-1.00000001"},
                       "parameter ~watchdog_timeout must be a finite number of seconds > 0, got -1.00000001");
  expectRefusedAtStart("refuse_period", {"_rate:=20", "_reply_timeout:=0.05"},
                       "~reply_timeout 0.05 s must be shorter than the control period 1/~rate = 0.05 s");
  expectRefusedAtStart("refuse_short", {"_reply_timeout:=0.0075"}, "no reply could ever arrive in time");
}

// Generated input on every interface of the bridge: commands of wrong
// lengths (empty, huge), NaN/inf, out of range, valid ones between them,
// get_info and estop calls. No death, every refusal named, nothing
// non-finite or out of range reaches the (emulated) hand, and afterwards a
// valid command still moves it.
TEST(XhandBridgeNode, GeneratedCommandsAndServiceCallsNeverHurtTheBridge) {
  ros::NodeHandle nh;
  ros::ServiceClient info = nh.serviceClient<modex::GetHandInfo>("/hand/get_info", true);
  ros::ServiceClient stop = nh.serviceClient<std_srvs::SetBool>("/hand/estop", true);
  ASSERT_TRUE(info.waitForExistence(ros::Duration(20)));
  ASSERT_TRUE(stop.waitForExistence(ros::Duration(20)));
  ASSERT_TRUE(waitUntil([] { return watch->value("control", "refused_commands") != ""; }, 5.0));
  const double refused_before = watch->number("control", "refused_commands");
  std::mt19937_64 rng(20);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_int_distribution<int> kind(0, 9), index(0, 11), length(0, 40), exponent(-8, 300);
  int invalid = 0, valid = 0, calls = 0, failed_calls = 0;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3000; ++i) {
    modex::HandCommand c;
    c.action.resize(12);
    for (double& v : c.action) v = unit(rng);
    if (i % 500 == 250) {
      c.action.assign(1000000, 0.0);  // 8 MB of action
    } else switch (kind(rng)) {
      case 0: {
        int n = length(rng);
        if (n == 12) n = 0;
        c.action.resize(static_cast<size_t>(n), 0.5);
        break;
      }
      case 1: c.action[static_cast<size_t>(index(rng))] = nan; break;
      case 2: c.action[static_cast<size_t>(index(rng))] = (i % 2 ? inf : -inf); break;
      case 3: c.action[static_cast<size_t>(index(rng))] = (i % 2 ? 1 : -1) * (1 + std::pow(10.0, exponent(rng))); break;
      case 4: c.action[static_cast<size_t>(index(rng))] = (i % 2 ? 1.0 : -1.0); break;  // at the bounds: valid
      default: break;  // valid
    }
    bool ok = c.action.size() == 12u;
    for (double v : c.action) ok = ok && std::isfinite(v) && v >= -1.0 && v <= 1.0;
    (ok ? valid : invalid) += 1;
    commandPub().publish(c);
    if (i % 3 == 0) {
      modex::GetHandInfo g;
      ++calls;
      if (!info.call(g) || g.response.action_dim != 12) ++failed_calls;
    }
    if (i % 6 == 0) {
      std_srvs::SetBool e;
      e.request.data = (rng() % 2) == 0;
      ++calls;
      if (!stop.call(e) || !e.response.success || e.response.message.empty()) ++failed_calls;
    }
    ros::WallDuration(0.0005).sleep();
  }
  EXPECT_EQ(failed_calls, 0) << "of " << calls << " service calls";
  ASSERT_TRUE(estop(false));
  EXPECT_TRUE(waitUntil([&] { return watch->number("control", "refused_commands") >= refused_before + 0.9 * invalid; },
                        10.0))
      << watch->number("control", "refused_commands") - refused_before << " refused of " << invalid << " invalid ("
      << valid << " valid)";
  EXPECT_LE(watch->number("control", "refused_commands"), refused_before + invalid) << "a valid command was refused";

  // each kind of refusal names what was wrong
  struct Named {
    std::vector<double> action;
    const char* says;
  };
  std::vector<Named> named = {
      {{}, "action has 0 values, the XHAND expects 12"},
      {std::vector<double>(1000000, 0.0), "action has 1000000 values"},
      {std::vector<double>(12, 0.0), "action[4] (index_1) is not finite"},
      {std::vector<double>(12, 0.0), "action[5] (index_2) is not finite"},
      {std::vector<double>(12, 0.0), "action[6] (mid_1) is -1.00000001, outside [-1, 1]"},
  };
  named[2].action[4] = nan;
  named[3].action[5] = -inf;
  named[4].action[6] = -1.00000001;
  for (const Named& n : named) {
    modex::HandCommand c;
    c.action = n.action;
    commandPub().publish(c);
    EXPECT_TRUE(waitUntil([&] { return watch->value("control", "last_refusal").find(n.says) != std::string::npos; },
                          5.0))
        << "expected '" << n.says << "', last refusal: " << watch->value("control", "last_refusal");
  }

  // the node still serves, and a valid command still moves the hand
  modex::GetHandInfo g;
  EXPECT_TRUE(info.call(g));
  const auto model = modex::xhand::XhandModel::load(modex::loadHand("xhand"));
  const double a = -0.3;
  auto err = [&] {
    std::lock_guard<std::mutex> l(watch->m);
    if (watch->truth.position.size() != 12u) return 1e9;
    double worst = 0;
    for (size_t j = 0; j < 12; ++j) {
      const double target = model.limits[j].lower + 0.5 * (a + 1.0) * (model.limits[j].upper - model.limits[j].lower);
      worst = std::max(worst, std::abs(watch->truth.position[j] - target));
    }
    return worst;
  };
  EXPECT_TRUE(waitUntil([&] { return err() < 0.05; }, 10.0, [&] { sendAction(a); })) << "worst joint error " << err();
  EXPECT_TRUE(waitUntil([] { return watch->mode == "position"; }, 2.0, [&] { sendAction(a); }));
  ASSERT_TRUE(waitUntil([] {
    std::lock_guard<std::mutex> l(watch->m);
    return watch->have_bad_targets;
  }, 5.0));
  std::lock_guard<std::mutex> l(watch->m);
  EXPECT_EQ(watch->bad_targets, 0u) << "joint targets non-finite or out of range reached the hand";
}

// ~send_on_command (the default): a command goes on the wire when it arrives. The /slow
// bridge polls every 5 s and lets a command start an exchange 2.5 s (half a period) after
// the last one; each command here is sent 2.8-4.4 s after the last exchange, so polled only
// it would wait at least 0.6 s for its reply (a state carrying that action), sent as it
// arrives it comes back in milliseconds.
TEST(XhandBridgeNode, ACommandGoesOnTheWireWithoutWaitingForTheNextPoll) {
  ros::NodeHandle nh;
  std::mutex m;
  std::vector<std::pair<ros::Time, double>> replies;  // the bridge's stamp (its exchange), action[0]
  ros::Subscriber sub = nh.subscribe<modex::HandState>("/slow/state", 50, [&](const modex::HandState::ConstPtr& st) {
    std::lock_guard<std::mutex> l(m);
    if (!st->action.empty()) replies.emplace_back(st->header.stamp, st->action[0]);
  });
  ros::Publisher pub = nh.advertise<modex::HandCommand>("/slow/command", 10);
  ASSERT_TRUE(waitUntil([&] { return pub.getNumSubscribers() > 0 && sub.getNumPublishers() > 0; }, 30.0));
  ASSERT_TRUE(waitUntil([&] {
    std::lock_guard<std::mutex> l(m);
    return !replies.empty();
  }, 30.0)) << "no state from the slow bridge";
  auto last_exchange = [&] {
    std::lock_guard<std::mutex> l(m);
    ros::Time t;
    for (const auto& r : replies) t = std::max(t, r.first);
    return t;
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> phase(2.8, 4.4);
  int trial = 0;
  for (double a : {0.25, -0.35, 0.45, -0.15}) {
    const ros::Time send_at = last_exchange() + ros::Duration(phase(rng));
    while (ros::Time::now() < send_at) ros::WallDuration(0.005).sleep();
    modex::HandCommand c;
    c.action.assign(12, a);
    const ros::Time sent = ros::Time::now();
    pub.publish(c);
    double delay = -1;
    waitUntil([&] {
      std::lock_guard<std::mutex> l(m);
      for (const auto& r : replies) {
        if (r.first > sent && std::abs(r.second - a) < 1e-6) {
          delay = (r.first - sent).toSec();
          return true;
        }
      }
      return false;
    }, 10.0);
    ASSERT_GE(delay, 0.0) << "command " << trial << " (" << a << ") never came back";
    EXPECT_LT(delay, 0.3) << "command " << trial << " waited for the poll";
    ++trial;
  }
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_xhand_bridge");
  ros::NodeHandle nh;
  Watch w;
  watch = &w;
  return RUN_ALL_TESTS();
}

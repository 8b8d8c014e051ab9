// rostest for planner_node: plan and reach through ROS against the sim hand,
// and every bad request answered with a reason and no motion.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "fake_llm_server.h"
#include "modex/Gesture.h"
#include "modex/GetHandInfo.h"
#include "modex/HandState.h"
#include "modex/PlanReach.h"
#include "modex/Reach.h"
#include "modex/StepHand.h"
#include "modex/core/explore.h"
#include "modex/gesture/library.h"
#include "modex/gesture/script_cost.h"
#include "modex/learn/trainer.h"
#include "modex/plan/reach_eval.h"
#include "ros_test_wait.h"
#include "planner_model_params.h"
#include "small_models.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {
std::vector<torch::Tensor> g_targets;
fs::path g_dir;
std::mutex g_mutex;
double g_last_stamp = -1;
std::vector<double> g_last_tips;

std::vector<double> asVector(const torch::Tensor& t) {
  const torch::Tensor d = t.to(torch::kFloat64).contiguous();
  return std::vector<double>(d.data_ptr<double>(), d.data_ptr<double>() + d.numel());
}

double lastStamp() {
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_last_stamp;
}

modex::Reach reach(const std::vector<double>& target, const std::string& method = "") {
  modex::Reach r;
  r.request.target = target;
  r.request.method = method;
  EXPECT_TRUE(ros::service::call("/planner/reach", r));
  return r;
}

modex::Gesture callGesture(const std::string& name, const std::string& text = "", const std::string& save_as = "") {
  modex::Gesture g;
  g.request.name = name;
  g.request.text = text;
  g.request.save_as = save_as;
  EXPECT_TRUE(ros::service::call("/planner/gesture", g));
  return g;
}

// A hand under /stalled_hand that answers get_info (the sim hand's answer) and
// step, but publishes one state at most: a hand that stopped, or never started.
struct StalledHand {
  modex::GetHandInfo::Response info;
  ros::ServiceServer info_srv, step_srv;
  ros::Publisher state_pub;
  std::atomic<int> steps{0};

  void advertise(ros::NodeHandle& nh) {
    modex::GetHandInfo real;
    ros::service::waitForService("/hand/get_info", ros::Duration(60));
    EXPECT_TRUE(ros::service::call("/hand/get_info", real));
    info = real.response;
    state_pub = nh.advertise<modex::HandState>("/stalled_hand/state", 1, true);
    info_srv = nh.advertiseService<modex::GetHandInfo::Request, modex::GetHandInfo::Response>(
        "/stalled_hand/get_info", [this](auto&, auto& res) {
          res = info;
          return true;
        });
    step_srv = nh.advertiseService<modex::StepHand::Request, modex::StepHand::Response>(
        "/stalled_hand/step", [this](auto&, auto& res) {
          ++steps;
          res.success = false;  // it takes the action and never reports a state
          res.message = "stalled";
          return true;
        });
  }

  void publishOnce(const std::vector<double>& tips) {
    modex::HandState s;
    s.header.stamp = ros::Time::now();
    for (size_t k = 0; k + 2 < tips.size(); k += 3) {
      geometry_msgs::Point p;
      p.x = tips[k], p.y = tips[k + 1], p.z = tips[k + 2];
      s.fingertips.push_back(p);
    }
    state_pub.publish(s);
  }
};
StalledHand g_stalled;

double tipDistance(const std::vector<double>& tips, int a, int b) {
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (tips[3 * a + k] - tips[3 * b + k]) * (tips[3 * a + k] - tips[3 * b + k]);
  return std::sqrt(d);
}
}  // namespace

TEST(PlannerNode, ReachesTargetsThroughRos) {
  int reached = 0;
  for (int i = 0; i < 5; ++i) {
    const auto r = reach(asVector(g_targets[i]));
    ASSERT_TRUE(r.response.success) << r.response.message;
    EXPECT_EQ(r.response.steps, 1);  // quasi-static: a single step
    EXPECT_EQ(r.response.step_ms.size(), 1u);
    reached += r.response.reached;
    if (r.response.reached) EXPECT_LT(r.response.final_error_m, 0.015);
  }
  std::printf("[ reach    ] through ROS: %d of 5 reached (>= 3)\n", reached);
  EXPECT_GE(reached, 3) << "of 5 targets";
}

TEST(PlannerNode, PlanReturnsAPlanWithoutMovingTheHand) {
  const double before = lastStamp();
  modex::PlanReach p;
  p.request.target = asVector(g_targets[0]);
  p.request.method = "fm_cem";
  ASSERT_TRUE(ros::service::call("/planner/plan", p));
  ASSERT_TRUE(p.response.success) << p.response.message;
  EXPECT_EQ(p.response.horizon, 1);
  EXPECT_EQ(p.response.actions.size(), 16u);
  EXPECT_EQ(p.response.predicted.size(), 12u);
  EXPECT_EQ(p.response.samples, 2000);
  for (double a : p.response.actions) EXPECT_LE(std::abs(a), 1.0);
  EXPECT_EQ(lastStamp(), before);
}

TEST(PlannerNode, BadRequestsFailWithAReasonAndNothingMoves) {
  const double before = lastStamp();
  auto expectFailure = [](const modex::Reach& r, const std::string& words) {
    EXPECT_FALSE(r.response.success);
    EXPECT_NE(r.response.message.find(words), std::string::npos) << r.response.message;
  };
  expectFailure(reach(std::vector<double>(9, 0.05)), "needs 12");
  std::vector<double> nan = asVector(g_targets[0]);
  nan[4] = std::nan("");
  expectFailure(reach(nan), "target[4] is not finite");
  expectFailure(reach(asVector(g_targets[0]), "teleport"), "unknown method 'teleport'");
  ros::param::set("/planner/forward_model", "/no/such/model.modex");
  expectFailure(reach(asVector(g_targets[0])), "/no/such/model.modex");
  EXPECT_EQ(lastStamp(), before) << "a failed plan must not move the hand";
  ros::param::set("/planner/forward_model", (g_dir / "forward.modex").string());
  // The same file written again (trainer_node retraining to one output) is loaded again on
  // the next request, not planned around: here replaced by bytes that are no model, refused
  // naming the file; put back, it plans again.
  const fs::path model = g_dir / "forward.modex", kept = g_dir / "forward.kept", swap = g_dir / "forward.swap";
  fs::copy_file(model, kept, fs::copy_options::overwrite_existing);
  std::ofstream(swap.string()) << "not a model file";
  fs::rename(swap, model);
  modex::PlanReach p;
  p.request.target = asVector(g_targets[0]);
  ASSERT_TRUE(ros::service::call("/planner/plan", p));
  EXPECT_FALSE(p.response.success) << "planned with the model loaded before the file changed";
  EXPECT_NE(p.response.message.find(model.string()), std::string::npos) << p.response.message;
  fs::rename(kept, model);
  ASSERT_TRUE(ros::service::call("/planner/plan", p));
  EXPECT_TRUE(p.response.success) << p.response.message;
}

// Allegro fingertips in the state: index 0, middle 1, ring 2, thumb 3.
TEST(PlannerNode, AHandThatPublishesNoStateFailsTheRequestAndTheNodeStays) {
  // never published: nothing is planned or sent
  modex::Reach r;
  r.request.target = asVector(g_targets[0]);
  ASSERT_TRUE(ros::service::call("/planner_stalled/reach", r));
  EXPECT_FALSE(r.response.success);
  EXPECT_NE(r.response.message.find("/stalled_hand/state"), std::string::npos) << r.response.message;
  EXPECT_EQ(g_stalled.steps.load(), 0);
  modex::PlanReach p;
  p.request.target = r.request.target;
  ASSERT_TRUE(ros::service::call("/planner_stalled/plan", p));
  EXPECT_FALSE(p.response.success);
  EXPECT_NE(p.response.message.find("no fresh state"), std::string::npos) << p.response.message;

  // one state, then silence after the first step: the reach stops there with the reason
  std::vector<double> tips;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    tips = g_last_tips;
  }
  ASSERT_FALSE(tips.empty());
  for (size_t k = 2; k < tips.size(); k += 3) tips[k] += 0.05;  // 5 cm off: the target is not reached as it stands
  g_stalled.publishOnce(tips);
  ros::WallDuration(0.3).sleep();
  r.request.max_steps = 3;
  ASSERT_TRUE(ros::service::call("/planner_stalled/reach", r));
  EXPECT_FALSE(r.response.success);
  EXPECT_NE(r.response.message.find("no fresh state"), std::string::npos) << r.response.message;
  EXPECT_EQ(g_stalled.steps.load(), 1) << "one action sent, then the planner waited for a state that never came";

  // the node is still there and answers
  ASSERT_TRUE(ros::service::call("/planner_stalled/reach", r));
  EXPECT_FALSE(r.response.success);
}

TEST(PlannerNodeGesture, LibraryGestureIsRealisedOnTheHand) {
  const double before = lastStamp();
  std::vector<double> start;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    start = g_last_tips;
  }
  ASSERT_EQ(start.size(), 12u);
  const modex::Gesture g = callGesture("ok");
  ASSERT_TRUE(g.response.success) << g.response.message;
  EXPECT_EQ(g.response.function_name, "gesture_ok_allegro");
  EXPECT_EQ(g.response.evaluated_in, "in-process");  // the package's own library
  EXPECT_GE(g.response.steps, 1);
  ASSERT_EQ(g.response.final_fingertips.size(), 12u);
  // the small test models are not good enough for the 2 cm check (test_gesture has that):
  // here, the gesture's cost must have fallen and the thumb come towards the index
  const HandDescription allegro = loadHand("allegro");
  gesture::ScriptCost cost(modex::gesture::GestureLibrary::load(modex::gesture::GestureLibrary::defaultPath("allegro"),
                                                                "allegro").find("ok")->source,
                           gesture::loadConventions(allegro), torch::zeros({12}));
  const std::vector<float> s0(start.begin(), start.end());
  EXPECT_LT(g.response.final_cost, cost.ofStates(torch::tensor(s0)).item<double>() - 0.02);
  EXPECT_LT(tipDistance(g.response.final_fingertips, 3, 0), tipDistance(start, 3, 0) - 0.02);
  EXPECT_GT(lastStamp(), before) << "the hand did not move";
  EXPECT_FALSE(callGesture("no_such_gesture").response.success);
}

TEST(PlannerNodeGesture, TextRequestGoesThroughTheLlmAndIsSaved) {
  modex::testing::FakeLlmServer server;
  const std::string scissors = modex::gesture::GestureLibrary::load(
      modex::gesture::GestureLibrary::defaultPath("allegro"), "allegro").find("scissors")->source;
  server.setReplies({modex::testing::CannedReply::chat("Here you are:\n```python\n" + scissors + "```\n")});
  const std::string library = (g_dir / "allegro_gestures.yaml").string();
  fs::copy_file(modex::gesture::GestureLibrary::defaultPath("allegro"), library, fs::copy_options::overwrite_existing);
  ros::param::set("/planner/llm_url", server.url());
  ros::param::set("/planner/llm_model", "canned");
  ros::param::set("/planner/gesture_library", library);
  const modex::Gesture g = callGesture("", "scissors, please", "scissors_llm");
  ASSERT_TRUE(g.response.success) << g.response.message;
  EXPECT_EQ(g.response.function_name, "gesture_scissors_allegro");
  EXPECT_EQ(g.response.cost_source, scissors);
  EXPECT_EQ(g.response.evaluated_in, "sandbox");  // an LLM wrote it
  ASSERT_EQ(server.requests().size(), 1u);
  EXPECT_NE(server.requests()[0].body.find("scissors, please"), std::string::npos);
  // saved: the library now has it, and it runs by name
  const auto lib = modex::gesture::GestureLibrary::load(library, "allegro");
  ASSERT_NE(lib.find("scissors_llm"), nullptr);
  EXPECT_EQ(lib.find("scissors_llm")->source, scissors);
  const modex::Gesture saved = callGesture("scissors_llm");
  EXPECT_TRUE(saved.response.success) << saved.response.message;
  EXPECT_EQ(saved.response.evaluated_in, "sandbox") << "saved from an LLM: still not trusted";
}

TEST(PlannerNodeGesture, BrokenOrHostileRepliesAreRefusedAndTheHandStays) {
  modex::testing::FakeLlmServer server;
  ros::param::set("/planner/llm_url", server.url());
  const std::vector<std::pair<std::string, std::string>> replies = {
      {"I cannot help with that.", "no Python function"},
      {"```python\ndef gesture_x_allegro(fingertip_position):\n    import os\n    return fingertip_position[:,0,0]\n```",
       "imports are not allowed"},
      {"def gesture_x_allegro(fingertip_position):\n    while True:\n        pass\n    return fingertip_position[:,0,0]\n",
       "while loops are not allowed"},
      {"def gesture_x_allegro(fingertip_position):\n    return torch.sqrt(fingertip_position[:,0,0] - 1.0)\n", "non-finite"},
      {"def gesture_x_allegro(fingertip_position):\n    return fingertip_position\n", "expected one cost per sample"},
      {"def gesture_x_allegro(fingertip_position):\n    torch.save(fingertip_position, 'x')\n    return fingertip_position[:,0,0]\n",
       "torch.save is not on the allow-list"}};
  for (const auto& [reply, why] : replies) {
    SCOPED_TRACE(reply);
    server.setReplies({modex::testing::CannedReply::chat(reply)});
    const double before = lastStamp();
    const modex::Gesture g = callGesture("", "something");
    EXPECT_FALSE(g.response.success);
    EXPECT_NE(g.response.message.find(why), std::string::npos) << g.response.message;
    EXPECT_EQ(lastStamp(), before) << "the hand moved";
  }
  server.setReplies({{503, "overloaded", 0}});
  ros::param::set("/planner/llm_retries", 0);
  const modex::Gesture g = callGesture("", "something");
  EXPECT_FALSE(g.response.success);
  EXPECT_NE(g.response.message.find("HTTP 503"), std::string::npos) << g.response.message;
  modex::Gesture both;
  both.request.name = "ok";
  both.request.text = "ok";
  ASSERT_TRUE(ros::service::call("/planner/gesture", both));
  EXPECT_NE(both.response.message.find("exactly one"), std::string::npos);
}

namespace {
modex::Gesture callSource(const std::string& source, const std::string& service = "/planner/gesture", int max_steps = 0) {
  modex::Gesture g;
  g.request.source = source;
  g.request.max_steps = max_steps;
  EXPECT_TRUE(ros::service::call(service, g));
  return g;
}
const std::string kHead = "def gesture_bad_allegro(fingertip_position):\n";
}  // namespace

TEST(PlannerNodeSandbox, SourcesRunInTheSandboxAndHostileOnesAreRefusedWithTheLimit) {
  const std::string scissors = modex::gesture::GestureLibrary::load(
      modex::gesture::GestureLibrary::defaultPath("allegro"), "allegro").find("scissors")->source;
  const modex::Gesture good = callSource(scissors);
  ASSERT_TRUE(good.response.success) << good.response.message;
  EXPECT_EQ(good.response.evaluated_in, "sandbox");

  const std::vector<std::pair<std::string, std::string>> hostile = {
      {kHead + "    s = fingertip_position[:,0,0].mean().expand(1000000, 1000000).sum()\n"
               "    return fingertip_position[:,0,0] + 0.0 * s\n",
       "did not return within"},
      {kHead + "    s = fingertip_position[:,0,0].mean().expand(16384, 16384).exp().sum()\n"
               "    return fingertip_position[:,0,0] + 0.0 * s\n",
       "memory limit of 512 MB"},
      // growing: whichever limit it meets first
      {kHead + "    s = fingertip_position.reshape(-1)\n    for i in range(30):\n        s = torch.cat([s, s])\n"
               "    return fingertip_position[:,0,0] + 0.0 * s.sum()\n",
       "memory limit|did not return within"},
      {kHead + "    fingertip_position = fingertip_position.expand(400, 100000, 3)\n    s = fingertip_position[:,0,0]\n"
               "    for i in range(fingertip_position.shape[1]):\n        s = s + 1\n    return s\n",
       "may not be assigned to"},
      {kHead + "    return " + std::string(40, '(') + "fingertip_position[:,0,0]" + std::string(40, ')') + "\n",
       "nested more than 16 deep"},
      {kHead + "    torch.save(fingertip_position, '/tmp/modex_x.pt')\n    return fingertip_position[:,0,0]\n",
       "torch.save is not on the allow-list"},
  };
  for (const auto& [source, why] : hostile) {
    SCOPED_TRACE(source.substr(0, 200));
    const double before = lastStamp();
    const ros::WallTime t0 = ros::WallTime::now();
    const modex::Gesture g = callSource(source);
    // generous: this includes waiting for the fresh helper that replaced a killed one
    EXPECT_LT((ros::WallTime::now() - t0).toSec(), 10.0);
    EXPECT_FALSE(g.response.success);
    const auto bar = why.find('|');
    EXPECT_TRUE(g.response.message.find(why.substr(0, bar)) != std::string::npos ||
                (bar != std::string::npos && g.response.message.find(why.substr(bar + 1)) != std::string::npos))
        << g.response.message;
    EXPECT_EQ(lastStamp(), before) << "the hand moved";
  }
  // the node is alive and serves the next request
  const modex::Gesture again = callSource(scissors);
  EXPECT_TRUE(again.response.success) << again.response.message;
  modex::PlanReach p;
  p.request.target = asVector(g_targets[0]);
  ASSERT_TRUE(ros::service::call("/planner/plan", p));
  EXPECT_TRUE(p.response.success) << p.response.message;
}

TEST(PlannerNodeSandbox, StopEndsAGestureWhoseEvaluationIsSlow) {
  // accepted (a few ms a call on the probe), but a long gesture: 100 steps (the most a request may ask) of two CEMs
  const std::string slow = kHead + "    s = fingertip_position[:,0,0]\n    for i in range(4):\n"
                                   "        s = s + 0.0 * fingertip_position[:,0,0].mean().expand(1500, 1500).exp().mean()\n"
                                   "    return s\n";
  modex::Gesture g;
  std::atomic<bool> done{false};
  ros::WallTime answered;
  const double before = lastStamp();
  std::thread caller([&] {
    g = callSource(slow, "/planner/gesture", 100);
    answered = ros::WallTime::now();
    done = true;
  });
  // a ~stop before the gesture has started is forgotten when it starts: stop once the hand has
  // moved (in lockstep only a gesture's steps move it), after the sandbox's compile and probe
  EXPECT_TRUE(modex_test::waitUntil([&] {
    std::lock_guard<std::mutex> lock(g_mutex);
    return g_last_stamp > before || done;
  }, 60)) << "the gesture never moved the hand";
  EXPECT_FALSE(done.load()) << g.response.message;
  std_srvs::Trigger stop;
  const ros::WallTime t_stop = ros::WallTime::now();
  EXPECT_TRUE(ros::service::call("/planner/stop", stop));
  caller.join();
  EXPECT_LT((answered - t_stop).toSec(), 1.0) << "~stop took effect only after " << (answered - t_stop).toSec() << " s";
  EXPECT_EQ(g.response.evaluated_in, "sandbox");
  EXPECT_NE(g.response.message.find("stopped"), std::string::npos) << g.response.message;
  EXPECT_LT(g.response.steps, 100);
  const double held = lastStamp();
  ros::WallDuration(0.5).sleep();
  EXPECT_EQ(lastStamp(), held) << "the hand kept moving after ~stop";
  // and the node serves again
  EXPECT_TRUE(callGesture("ok").response.success);
}

TEST(PlannerNodeSandbox, WithoutTheSandboxSourcesAreRefusedAndLibraryGesturesAreNot) {
  // planner_stalled was started with ~cost_sandbox naming no executable
  const modex::Gesture g = callSource("def gesture_x_allegro(fingertip_position):\n    return fingertip_position[:,0,0]\n",
                                      "/planner_stalled/gesture");
  EXPECT_FALSE(g.response.success);
  EXPECT_NE(g.response.message.find("cost sandbox"), std::string::npos) << g.response.message;
  EXPECT_NE(g.response.message.find("/no/such/modex_cost_sandbox"), std::string::npos) << g.response.message;
  // a library gesture gets past the sandbox question (and fails there only for want of the hand's state)
  modex::Gesture lib;
  lib.request.name = "ok";
  ASSERT_TRUE(ros::service::call("/planner_stalled/gesture", lib));
  EXPECT_EQ(lib.response.message.find("cost sandbox"), std::string::npos) << lib.response.message;
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_planner_node");
  ros::NodeHandle nh;
  const boost::function<void(const modex::HandState::ConstPtr&)> on_state = [](const auto& s) {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_last_stamp = s->header.stamp.toSec();
    g_last_tips.clear();
    for (const auto& p : s->fingertips) g_last_tips.insert(g_last_tips.end(), {p.x, p.y, p.z});
  };
  ros::Subscriber sub = nh.subscribe<modex::HandState>("/hand/state", 10, on_state);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  g_stalled.advertise(nh);  // before the second planner gives up waiting for its hand

  // small quasi-static models of the allegro, trained here, handed to the planner by parameter
  const fs::path dir = fs::temp_directory_path() / ("modex_planner_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto small = modex::testing::trainSmallAllegroModels();
  g_targets = small.targets;
  modex::testing::giveModelsToPlanners(small.models, dir, {"/planner", "/planner_stalled"});
  g_dir = dir;
  ros::service::waitForService("/planner/reach", ros::Duration(60));
  ros::service::waitForService("/planner_stalled/reach", ros::Duration(60));
  const int rc = RUN_ALL_TESTS();
  ros::shutdown();
  return rc;
}

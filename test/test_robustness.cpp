// rostest: every service of sim_hand_node, trainer_node and planner_node under
// thousands of generated bad requests (wrong lengths, NaN/inf, empty and huge
// arrays, unknown names, paths that are not readable files, negative and huge
// counts). Every refusal must name the field at fault, nothing may move, no
// node may die, and valid requests must still succeed afterwards. Plus the long
// work: a bounded sim step, and cancel during a topic collection and a training.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>
#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <filesystem>
#include <functional>
#include <future>
#include <limits>
#include <mutex>
#include <random>

#include "modex/FineTuneModel.h"
#include "modex/Gesture.h"
#include "modex/HandState.h"
#include "modex/PlanReach.h"
#include "modex/Reach.h"
#include "modex/SetActuatorFault.h"
#include "modex/StepHand.h"
#include "modex/TrainModel.h"
#include "modex/TrainProgress.h"
#include "modex/Transition.h"
#include "modex/core/explore.h"
#include "modex/core/sim_hand.h"
#include "modex/learn/internal_model.h"
#include "modex/ros/transition_bag.h"
#include "ros_test_wait.h"

namespace fs = std::filesystem;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

fs::path g_dir;
std::string g_bag, g_mismatched_bag, g_fifo, g_forward, g_inverse;
std::mutex g_mutex;
double g_last_stamp = -1;
std::vector<double> g_tips;

double lastStamp() {
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_last_stamp;
}

std::vector<double> currentTips() {
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_tips;
}

// A path that is fine up to an embedded NUL: the OS would see only the part before it.
std::string withNul(const std::string& path) { return path + std::string(1, '\0') + "junk"; }

// Paths a reader must refuse, each before it opens anything.
std::vector<std::string> badInputPaths() {
  return {"", (g_dir / "no_such_file").string(), g_dir.string(), g_fifo, "/dev/zero", "/dev/null",
          withNul(g_bag), std::string(5000, 'a'), "/proc/self"};
}
// Paths a writer must refuse.
std::vector<std::string> badOutputPaths() {
  return {"", "/no/such/folder/x.modex", g_dir.string(), "/dev/null", withNul((g_dir / "x.modex").string()),
          (g_dir / std::string(5000, 'b')).string(), (g_dir / "no_such_folder" / "x.modex").string()};
}

template <typename Srv>
bool call(const std::string& name, Srv& srv) {
  ros::ServiceClient c = ros::NodeHandle().serviceClient<Srv>(name);
  return c.waitForExistence(ros::Duration(30)) && c.call(srv);
}

// Sends `count` requests, each the valid `base` with one fault from `faults`
// (chosen at random, seeded), and checks each refusal names what the fault
// says. Persistent connections: most refusals take microseconds.
template <typename Srv>
struct Fault {
  std::string expect;  // a word the refusal must contain (the field)
  std::function<void(typename Srv::Request&)> apply;
};

template <typename Srv>
void sendGenerated(const std::string& service, const typename Srv::Request& base, const std::vector<Fault<Srv>>& faults,
                   int count, unsigned seed) {
  ros::ServiceClient client = ros::NodeHandle().serviceClient<Srv>(service, true);
  ASSERT_TRUE(client.waitForExistence(ros::Duration(30))) << service;
  std::mt19937 rng(seed);
  int wrong = 0;
  for (int i = 0; i < count; ++i) {
    const size_t k = rng() % faults.size();
    Srv srv;
    srv.request = base;
    faults[k].apply(srv.request);
    if (!client.isValid()) client = ros::NodeHandle().serviceClient<Srv>(service, true);
    ASSERT_TRUE(client.call(srv)) << service << " did not answer request " << i << " (fault " << k << ": "
                                  << faults[k].expect << "): did the node die?";
    const bool ok = !srv.response.success && srv.response.message.find(faults[k].expect) != std::string::npos;
    if (!ok && ++wrong <= 10) {
      ADD_FAILURE() << service << " fault " << k << " (expected a refusal naming '" << faults[k].expect
                    << "'): success " << int(srv.response.success) << ", message: " << srv.response.message;
    }
  }
  EXPECT_EQ(wrong, 0) << "of " << count << " generated requests to " << service;
}

// Numbers that no count or size field may take.
const std::vector<long long> kBadCounts = {-1, -7, INT_MIN, INT_MAX, 100000000};

modex::TrainModel::Request validTrain(const std::string& output) {
  modex::TrainModel::Request r;
  r.kind = "forward";
  r.bags = {g_bag};
  r.output = output;
  r.epochs = 2;
  r.hidden = {16};
  return r;
}

}  // namespace

// First: small models of the Allegro through the trainer itself (the other tests plan with them).
TEST(Robustness, TrainerTrainsSmallModelsFromABag) {
  for (const std::string kind : {"forward", "inverse"}) {
    modex::TrainModel t;
    t.request = validTrain((g_dir / (kind + ".modex")).string());
    t.request.kind = kind;
    ASSERT_TRUE(call("/trainer/train", t));
    ASSERT_TRUE(t.response.success) << t.response.message;
    EXPECT_EQ(t.response.epochs_run, 2);
  }
  g_forward = (g_dir / "forward.modex").string();
  g_inverse = (g_dir / "inverse.modex").string();
  ros::param::set("/planner/forward_model", g_forward);
  ros::param::set("/planner/inverse_model", g_inverse);
  modex::PlanReach p;
  p.request.target = currentTips();
  ASSERT_TRUE(call("/planner/plan", p));
  EXPECT_TRUE(p.response.success) << p.response.message;
}

TEST(Robustness, SimHandRefusesGeneratedStepsAndFaultsAndNothingMoves) {
  const double before = lastStamp();
  modex::StepHand::Request step;
  step.action = std::vector<double>(16, 0.1);
  step.steps = 1;
  std::vector<Fault<modex::StepHand>> faults;
  for (long long n : {0LL, -1LL, (long long)INT_MIN, (long long)INT_MAX, 1000000LL, 1001LL}) {
    faults.push_back({"steps", [n](auto& r) { r.steps = static_cast<int>(n); }});
  }
  faults.push_back({"steps", [](auto& r) { r.steps = 201, r.setting = "quasi_static"; }});
  for (size_t len : {1ul, 3ul, 15ul, 17ul, 32ul, 1000ul}) {
    faults.push_back({"action", [len](auto& r) { r.action.assign(len, 0.0); }});
  }
  for (double bad : {kNaN, kInf, -kInf}) {
    for (int at : {0, 7, 15}) {
      faults.push_back({"action[" + std::to_string(at) + "]", [bad, at](auto& r) { r.action[at] = bad; }});
    }
  }
  for (const std::string& s : std::vector<std::string>{"sideways", "QUASI_STATIC", "quasi_static ", withNul("sequential"), std::string(3000, 's')}) {
    faults.push_back({"setting", [s](auto& r) { r.setting = s; }});
  }
  sendGenerated<modex::StepHand>("/hand/step", step, faults, 1500, 1);

  modex::SetActuatorFault::Request fault;
  fault.actuator = "*";
  fault.fault = "fatigue";
  fault.scale = 0.5;
  std::vector<Fault<modex::SetActuatorFault>> fault_faults;
  for (const std::string& a : std::vector<std::string>{"", "nope", "index_0 ", withNul("*"), std::string(10000, 'x')}) {
    fault_faults.push_back({"actuator", [a](auto& r) { r.actuator = a; }});
  }
  for (const std::string& f : std::vector<std::string>{"", "tired", "NONE", withNul("none")}) {
    fault_faults.push_back({"fault", [f](auto& r) { r.fault = f; }});
  }
  for (double s : {kNaN, kInf, -kInf, -0.5, 1.5, 1e300}) {
    fault_faults.push_back({"scale", [s](auto& r) { r.scale = s; }});
  }
  fault_faults.push_back({"scale", [](auto& r) { r.fault = "broken", r.scale = kNaN; }});
  sendGenerated<modex::SetActuatorFault>("/hand/set_fault", fault, fault_faults, 500, 2);
  EXPECT_EQ(lastStamp(), before) << "a refused request moved the hand";
}

TEST(Robustness, SimHandStepIsBoundedAndFast) {
  // the largest allowed call (Allegro sequential: 10000 frames / 10) returns in about a second at most
  modex::StepHand s;
  s.request.steps = 1000;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(call("/hand/step", s));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(s.response.success) << s.response.message;
  std::printf("largest step call: %d allegro sequential steps in %.3f s\n", s.request.steps, seconds);
  EXPECT_LT(seconds, 10.0);
  s.request.steps = 1001;
  ASSERT_TRUE(call("/hand/step", s));
  EXPECT_FALSE(s.response.success);
  EXPECT_NE(s.response.message.find("[1, 1000]"), std::string::npos) << s.response.message;
  modex::StepHand q;
  q.request.steps = 200;
  q.request.setting = "quasi_static";
  ASSERT_TRUE(call("/hand/step", q));
  EXPECT_TRUE(q.response.success) << q.response.message;
}

TEST(Robustness, TrainerRefusesGeneratedRequests) {
  const std::string output = (g_dir / "generated.modex").string();
  const modex::TrainModel::Request base = validTrain(output);
  std::vector<Fault<modex::TrainModel>> faults;
  for (const std::string& k : std::vector<std::string>{"", "sideways", "Forward", withNul("forward"), std::string(2000, 'k')}) {
    faults.push_back({"kind", [k](auto& r) { r.kind = k; }});
  }
  for (const std::string& p : badInputPaths()) {
    faults.push_back({"bags[0]", [p](auto& r) { r.bags = {p}; }});
    faults.push_back({"bags[1]", [p](auto& r) { r.bags.push_back(p); }});
  }
  faults.push_back({"bags", [](auto& r) { r.bags.assign(1001, g_bag); }});
  faults.push_back({"bags and topic", [](auto& r) { r.topic = "/hand/transitions"; }});
  faults.push_back({"bags and topic", [](auto& r) { r.bags.clear(); }});
  for (const std::string& t : std::vector<std::string>{"bad topic!", "/hand/tran$itions", "1abc", withNul("/hand/transitions"), "~/x y"}) {
    faults.push_back({"topic", [t](auto& r) { r.bags.clear(), r.topic = t; }});
  }
  for (double v : {kNaN, kInf, -kInf, -1.0, 601.0, 1e9}) {
    faults.push_back({"collect_timeout", [v](auto& r) { r.collect_timeout = v; }});
    faults.push_back({"collect_timeout", [v](auto& r) { r.bags.clear(), r.topic = "/hand/transitions", r.collect_timeout = v; }});
  }
  for (const std::string& p : badOutputPaths()) faults.push_back({"output", [p](auto& r) { r.output = p; }});
  for (long long n : kBadCounts) {
    faults.push_back({"epochs", [n](auto& r) { r.epochs = static_cast<int>(n); }});
    faults.push_back({"batch_size", [n](auto& r) { r.batch_size = static_cast<int>(n); }});
    faults.push_back({"horizon", [n](auto& r) { r.horizon = static_cast<int>(n); }});
    faults.push_back({"patience", [n](auto& r) { r.patience = static_cast<int>(n); }});
    faults.push_back({"hidden[1]", [n](auto& r) { r.hidden = {8, static_cast<int>(n)}; }});
  }
  faults.push_back({"hidden[0]", [](auto& r) { r.hidden = {0}; }});
  faults.push_back({"hidden", [](auto& r) { r.hidden.assign(17, 8); }});
  faults.push_back({"hidden", [](auto& r) { r.hidden.assign(100000, 8); }});
  faults.push_back({"hidden", [](auto& r) { r.hidden = {4096, 4096, 4096}; }});  // 33.5M weights
  for (double v : {kNaN, kInf, -kInf, -1e-3, 1e30, 1.5}) {
    faults.push_back({"learning_rate", [v](auto& r) { r.learning_rate = v; }});
  }
  for (double v : {kNaN, kInf, -0.5, 1.5, -kInf}) faults.push_back({"discount", [v](auto& r) { r.discount = v; }});
  sendGenerated<modex::TrainModel>("/trainer/train", base, faults, 1500, 3);
  EXPECT_FALSE(fs::exists(output));

  modex::FineTuneModel::Request ft;
  ft.model = g_forward;
  ft.bags = {g_bag};
  ft.output = (g_dir / "tuned_generated.modex").string();
  std::vector<Fault<modex::FineTuneModel>> ft_faults;
  for (const std::string& p : badInputPaths()) {
    ft_faults.push_back({"model", [p](auto& r) { r.model = p; }});
    ft_faults.push_back({"bags[0]", [p](auto& r) { r.bags = {p}; }});
  }
  for (const std::string& p : badOutputPaths()) ft_faults.push_back({"output", [p](auto& r) { r.output = p; }});
  for (long long n : kBadCounts) {
    ft_faults.push_back({"samples", [n](auto& r) { r.samples = static_cast<int>(n); }});
    ft_faults.push_back({"eval_samples", [n](auto& r) { r.eval_samples = static_cast<int>(n); }});
    ft_faults.push_back({"epochs", [n](auto& r) { r.epochs = static_cast<int>(n); }});
  }
  for (double v : {kNaN, kInf, -1.0, 1e9}) {
    ft_faults.push_back({"collect_timeout", [v](auto& r) { r.collect_timeout = v; }});
  }
  ft_faults.push_back({"topic", [](auto& r) { r.bags.clear(), r.topic = "no spaces allowed"; }});
  sendGenerated<modex::FineTuneModel>("/trainer/fine_tune", ft, ft_faults, 500, 4);
  EXPECT_FALSE(fs::exists(ft.output));
}

TEST(Robustness, PlannerRefusesGeneratedRequestsAndNothingMoves) {
  const double before = lastStamp();
  const std::vector<double> tips = currentTips();
  ASSERT_EQ(tips.size(), 12u);
  std::vector<Fault<modex::PlanReach>> plan_faults;
  std::vector<Fault<modex::Reach>> reach_faults;
  auto both = [&](const std::string& expect, auto apply) {
    plan_faults.push_back({expect, apply});
    reach_faults.push_back({expect, apply});
  };
  for (size_t len : {0ul, 1ul, 3ul, 11ul, 13ul, 36ul, 1000ul}) {
    both("target has " + std::to_string(len), [len](auto& r) { r.target.assign(len, 0.05); });
  }
  both("target has 1000000", [](auto& r) { r.target.assign(1000000, 0.05); });  // 8 MB, refused by its length
  for (double bad : {kNaN, kInf, -kInf}) {
    for (int at : {0, 5, 11}) both("target[" + std::to_string(at) + "]", [bad, at](auto& r) { r.target[at] = bad; });
  }
  for (double far : {1e300, -1e300, 5.0, -1.5, 1e10}) {
    for (int at : {0, 11}) both("target[" + std::to_string(at) + "]", [far, at](auto& r) { r.target[at] = far; });
  }
  for (const std::string& m : std::vector<std::string>{"teleport", "MODEX", "sim_cem", withNul("modex"), std::string(5000, 'm'), " fm_cem"}) {
    both("method", [m](auto& r) { r.method = m; });
  }
  for (long long n : {-1LL, (long long)INT_MIN, 100001LL, (long long)INT_MAX}) {
    reach_faults.push_back({"max_steps", [n](auto& r) { r.max_steps = static_cast<int>(n); }});
  }
  for (double t : {kNaN, kInf, -kInf, -1.0, 1e7}) reach_faults.push_back({"timeout", [t](auto& r) { r.timeout = t; }});
  modex::PlanReach::Request plan;
  plan.target = tips;
  plan.method = "fm_cem";
  sendGenerated<modex::PlanReach>("/planner/plan", plan, plan_faults, 700, 5);
  modex::Reach::Request reach;
  reach.target = tips;
  reach.method = "fm_cem";
  sendGenerated<modex::Reach>("/planner/reach", reach, reach_faults, 700, 6);

  modex::Gesture::Request gesture;
  gesture.name = "ok";
  std::vector<Fault<modex::Gesture>> g_faults;
  for (const std::string& n : std::vector<std::string>{"no_such_gesture", "OK", withNul("ok"), "../ok"}) {
    g_faults.push_back({"name", [n](auto& r) { r.name = n; }});
  }
  g_faults.push_back({"name has 65", [](auto& r) { r.name = std::string(65, 'n'); }});
  g_faults.push_back({"exactly one", [](auto& r) { r.text = "thumbs up"; }});
  g_faults.push_back({"exactly one", [](auto& r) { r.source = "def gesture_x_allegro(fingertip_position):"; }});
  g_faults.push_back({"exactly one", [](auto& r) { r.name.clear(); }});
  g_faults.push_back({"text has 3000", [](auto& r) { r.name.clear(), r.text = std::string(3000, 't'); }});
  g_faults.push_back({"text", [](auto& r) { r.name.clear(), r.text = withNul("peace"); }});
  g_faults.push_back({"source has 30000", [](auto& r) { r.name.clear(), r.source = std::string(30000, 's'); }});
  g_faults.push_back({"source", [](auto& r) { r.name.clear(), r.source = withNul("def f(x):"); }});
  for (const std::string& s : std::vector<std::string>{"Bad Name", "../x", std::string(41, 'a'), withNul("fine"), "ok", "thumbs_up", "a-b", "é"}) {
    g_faults.push_back({"save_as", [s](auto& r) { r.save_as = s; }});
  }
  for (long long n : {-1LL, (long long)INT_MIN, 101LL, (long long)INT_MAX}) {
    g_faults.push_back({"max_steps", [n](auto& r) { r.max_steps = static_cast<int>(n); }});
  }
  sendGenerated<modex::Gesture>("/planner/gesture", gesture, g_faults, 700, 7);
  EXPECT_EQ(lastStamp(), before) << "a refused request moved the hand";
}

TEST(Robustness, PlannerRefusesModelFilesThatAreNotFiles) {
  const double before = lastStamp();
  modex::PlanReach p;
  p.request.target = currentTips();
  p.request.method = "fm_cem";
  for (const std::string& path : badInputPaths()) {
    // empty means "no model"; a NUL cannot travel in a parameter (XML-RPC)
    if (path.empty() || path.find('\0') != std::string::npos) continue;
    ros::param::set("/planner/forward_model", path);
    ASSERT_TRUE(call("/planner/plan", p)) << "the planner died on ~forward_model " << path;
    EXPECT_FALSE(p.response.success);
    EXPECT_NE(p.response.message.find("~forward_model"), std::string::npos) << p.response.message;
  }
  ros::param::set("/planner/forward_model", g_forward);
  EXPECT_EQ(lastStamp(), before);
}

// Diverged models (NaN weights; finite weights whose outputs overflow) are refused when
// loaded, and no plan from them is reported as a success.
TEST(Robustness, ADivergedModelIsRefusedAndNoPlanFromItSucceeds) {
  const double before = lastStamp();
  for (const float weight : {std::numeric_limits<float>::quiet_NaN(), 1e30f}) {
    modex::learn::InternalModel model = modex::learn::loadModel(g_forward);
    {
      torch::NoGradGuard no_grad;
      for (auto& p : model.net()->parameters()) p.fill_(weight);
    }
    const std::string path = (g_dir / "diverged_forward.modex").string();
    modex::learn::ModelInfo info = model.info();
    modex::learn::saveModel(path, info, model.net());
    ros::param::set("/planner/forward_model", path);
    for (const std::string method : {"fm_cem", "modex", "fm_rs", "fm_cem"}) {  // twice: refused again, not kept
      modex::PlanReach p;
      p.request.target = currentTips();
      p.request.method = method;
      ASSERT_TRUE(call("/planner/plan", p));
      EXPECT_FALSE(p.response.success) << method << ": " << p.response.message;
      EXPECT_NE(p.response.message.find("~forward_model '" + path + "'"), std::string::npos) << p.response.message;
      EXPECT_NE(p.response.message.find("not finite"), std::string::npos) << p.response.message;
      EXPECT_EQ(p.response.message.find("frame #"), std::string::npos) << "a libtorch backtrace: " << p.response.message;
    }
  }
  ros::param::set("/planner/forward_model", g_forward);
  EXPECT_EQ(lastStamp(), before) << "plan must not move the hand";
}

// Sparse files: their size is what a reader would have to take in.
TEST(Robustness, FilesOverTheSizeLimitAreRefusedBeforeTheyAreRead) {
  const std::string big_bag = (g_dir / "big.bag").string(), big_model = (g_dir / "big.modex").string();
  fs::copy_file(g_bag, big_bag);
  fs::resize_file(big_bag, 11u << 20);  // over the launch file's 10 MiB
  fs::copy_file(g_forward, big_model);
  fs::resize_file(big_model, 200u << 10);  // over 100 KiB
  modex::TrainModel t;
  t.request = validTrain((g_dir / "from_big.modex").string());
  t.request.bags = {g_bag, big_bag};
  ASSERT_TRUE(call("/trainer/train", t));
  EXPECT_FALSE(t.response.success);
  EXPECT_NE(t.response.message.find("bags[1] '" + big_bag + "' has 11534336 bytes, more than the limit of 10485760"),
            std::string::npos)
      << t.response.message;
  modex::FineTuneModel f;
  f.request.model = big_model;
  f.request.bags = {g_bag};
  f.request.output = (g_dir / "tuned_big.modex").string();
  ASSERT_TRUE(call("/trainer/fine_tune", f));
  EXPECT_FALSE(f.response.success);
  EXPECT_NE(f.response.message.find("model '" + big_model + "' has 204800 bytes"), std::string::npos)
      << f.response.message;
  ros::param::set("/planner/forward_model", big_model);
  modex::PlanReach p;
  p.request.target = currentTips();
  p.request.method = "fm_cem";
  ASSERT_TRUE(call("/planner/plan", p));
  EXPECT_FALSE(p.response.success);
  EXPECT_NE(p.response.message.find("~forward_model '" + big_model + "' has 204800 bytes"), std::string::npos)
      << p.response.message;
  ros::param::set("/planner/forward_model", g_forward);
}

TEST(Robustness, AMismatchedDimensionBagIsRefusedNamingBoth) {
  modex::TrainModel t;
  t.request = validTrain((g_dir / "mismatched.modex").string());
  t.request.bags = {g_mismatched_bag};
  ASSERT_TRUE(call("/trainer/train", t));
  EXPECT_FALSE(t.response.success);
  EXPECT_NE(t.response.message.find("state dim 9 and action dim 11"), std::string::npos) << t.response.message;
  EXPECT_NE(t.response.message.find("state dim 12 and action dim 16"), std::string::npos) << t.response.message;
  EXPECT_FALSE(fs::exists(t.request.output));
}

TEST(Robustness, CancelWhileIdleDoesNotStopTheNextTraining) {
  std_srvs::Trigger c;
  ASSERT_TRUE(call("/trainer/cancel", c));
  EXPECT_FALSE(c.response.success);
  EXPECT_NE(c.response.message.find("nothing is training"), std::string::npos) << c.response.message;
  modex::TrainModel t;
  t.request = validTrain((g_dir / "after_idle_cancel.modex").string());
  t.request.epochs = 4;
  ASSERT_TRUE(call("/trainer/train", t));
  ASSERT_TRUE(t.response.success) << t.response.message;
  EXPECT_EQ(t.response.epochs_run, 4);
}

TEST(Robustness, CancelDuringTopicCollectionReturnsPromptlyAndTheNextTrainingWorks) {
  const std::string output = (g_dir / "from_silent_topic.modex").string();
  // the trainer subscribes to the topic while it collects: a publisher here sees when it does
  ros::Publisher silent = ros::NodeHandle().advertise<modex::Transition>("/robustness/silent", 1);
  auto training = std::async(std::launch::async, [&] {
    modex::TrainModel t = {};
    t.request = validTrain(output);
    t.request.bags.clear();
    t.request.topic = "/robustness/silent";  // nothing is ever published here
    t.request.collect_timeout = 600;
    call("/trainer/train", t);
    return t.response;
  });
  ASSERT_TRUE(modex_test::waitForSubscriber(silent, 30)) << "the trainer never started collecting from the topic";
  ASSERT_EQ(training.wait_for(std::chrono::seconds(0)), std::future_status::timeout) << "collection ended by itself";
  // meanwhile the node serves: a second training is told who is busy, refusals still come at once
  modex::TrainModel second;
  second.request = validTrain((g_dir / "second.modex").string());
  ASSERT_TRUE(call("/trainer/train", second));
  EXPECT_FALSE(second.response.success);
  EXPECT_NE(second.response.message.find("busy: training '" + output + "'"), std::string::npos)
      << second.response.message;
  EXPECT_NE(second.response.message.find(" since "), std::string::npos) << second.response.message;
  modex::FineTuneModel f;
  f.request.model = g_forward;
  f.request.bags = {g_bag};
  f.request.output = (g_dir / "tuned_busy.modex").string();
  ASSERT_TRUE(call("/trainer/fine_tune", f));
  EXPECT_NE(f.response.message.find("busy"), std::string::npos) << f.response.message;
  second.request.epochs = -3;
  ASSERT_TRUE(call("/trainer/train", second));
  EXPECT_NE(second.response.message.find("epochs is -3"), std::string::npos) << second.response.message;

  std_srvs::Trigger c;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(call("/trainer/cancel", c));
  EXPECT_TRUE(c.response.success) << c.response.message;
  ASSERT_EQ(training.wait_for(std::chrono::seconds(5)), std::future_status::ready) << "cancel did not stop the collection";
  std::printf("collection cancelled in %.3f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  const modex::TrainModel::Response r = training.get();
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.message.find("cancelled while collecting"), std::string::npos) << r.message;
  EXPECT_FALSE(fs::exists(output));

  modex::TrainModel next;
  next.request = validTrain((g_dir / "after_cancel.modex").string());
  next.request.epochs = 3;
  ASSERT_TRUE(call("/trainer/train", next));
  ASSERT_TRUE(next.response.success) << next.response.message;
  EXPECT_EQ(next.response.epochs_run, 3);
}

TEST(Robustness, CancelStopsALongTrainingAfterItsEpoch) {
  const std::string output = (g_dir / "long.modex").string();
  // a cancel before the training has started is answered "nothing is training": wait for its first epoch
  std::atomic<int> epochs_seen{0};
  ros::Subscriber progress = ros::NodeHandle().subscribe<modex::TrainProgress>(
      "/trainer/progress", 100, [&](const modex::TrainProgress::ConstPtr& m) {
        if (m->job == output) ++epochs_seen;
      });
  ASSERT_TRUE(modex_test::waitUntil([&] { return progress.getNumPublishers() > 0; }, 30)) << "no /trainer/progress";
  auto training = std::async(std::launch::async, [&] {
    modex::TrainModel t;
    t.request = validTrain(output);
    t.request.epochs = 100000;  // hours, were it not cancelled
    t.request.patience = 100000;
    call("/trainer/train", t);
    return t.response;
  });
  ASSERT_TRUE(modex_test::waitUntil([&] { return epochs_seen > 0; }, 60)) << "the long training never reported an epoch";
  std_srvs::Trigger c;
  ASSERT_TRUE(call("/trainer/cancel", c));
  EXPECT_TRUE(c.response.success) << c.response.message;
  ASSERT_EQ(training.wait_for(std::chrono::seconds(10)), std::future_status::ready) << "cancel did not stop the training";
  const modex::TrainModel::Response r = training.get();
  EXPECT_TRUE(r.success) << r.message;  // the model as it stood is written
  EXPECT_LT(r.epochs_run, 100000);
  EXPECT_NE(r.message.find("cancelled"), std::string::npos) << r.message;
}

// Last: every node is still there and valid requests still work.
TEST(Robustness, AfterwardsEveryServiceIsThereAndValidRequestsSucceed) {
  for (const std::string& s : std::vector<std::string>{"/hand/get_info", "/hand/reset", "/hand/step", "/hand/set_fault", "/trainer/train",
                              "/trainer/fine_tune", "/trainer/cancel", "/planner/plan", "/planner/reach",
                              "/planner/gesture", "/planner/stop"}) {
    EXPECT_TRUE(ros::service::exists(s, false)) << s << " is gone";
  }
  modex::StepHand s;
  s.request.action = std::vector<double>(16, 0.2);
  s.request.steps = 2;
  ASSERT_TRUE(call("/hand/step", s));
  EXPECT_TRUE(s.response.success) << s.response.message;
  modex::PlanReach p;
  p.request.target = currentTips();
  p.request.method = "modex";
  ASSERT_TRUE(call("/planner/plan", p));
  ASSERT_TRUE(p.response.success) << p.response.message;
  for (double a : p.response.actions) EXPECT_TRUE(std::isfinite(a));
  EXPECT_TRUE(std::isfinite(p.response.cost));
  modex::Reach r;
  r.request.target = currentTips();
  ASSERT_TRUE(call("/planner/reach", r));
  EXPECT_TRUE(r.response.success) << r.response.message;
  modex::Gesture g;
  g.request.name = "ok";
  ASSERT_TRUE(call("/planner/gesture", g));
  EXPECT_TRUE(g.response.success) << g.response.message;
  modex::FineTuneModel f;
  f.request.model = g_forward;
  f.request.bags = {g_bag};
  f.request.samples = 200;
  f.request.eval_samples = 100;
  f.request.epochs = 2;
  f.request.output = (g_dir / "tuned.modex").string();
  ASSERT_TRUE(call("/trainer/fine_tune", f));
  EXPECT_TRUE(f.response.success) << f.response.message;
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_robustness");
  ros::NodeHandle nh;
  const boost::function<void(const modex::HandState::ConstPtr&)> on_state = [](const auto& s) {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_last_stamp = s->header.stamp.toSec();
    g_tips.clear();
    for (const auto& p : s->fingertips) g_tips.insert(g_tips.end(), {p.x, p.y, p.z});
  };
  ros::Subscriber sub = nh.subscribe<modex::HandState>("/hand/state", 10, on_state);
  ros::AsyncSpinner spinner(2);
  spinner.start();

  g_dir = fs::temp_directory_path() / ("modex_robustness_" + std::to_string(::getpid()));
  fs::create_directories(g_dir);
  g_fifo = (g_dir / "fifo.bag").string();
  if (::mkfifo(g_fifo.c_str(), 0600) != 0) std::perror("mkfifo");
  // quasi-static Allegro data, and a bag that names the Allegro with another hand's dims
  modex::ExploreConfig e;
  e.setting = modex::Setting::kQuasiStatic;
  e.transitions = 400;
  e.seed = 1;
  const modex::TransitionSet data = modex::explore(modex::SimModel::load(modex::loadHand("allegro")), e);
  g_bag = (g_dir / "allegro.bag").string();
  modex::ros_bridge::writeTransitionBag(g_bag, data);
  modex::TransitionSet wrong;
  wrong.hand = "allegro";
  wrong.setting = modex::Setting::kQuasiStatic;
  wrong.state_dim = 9;
  wrong.action_dim = 11;
  std::vector<float> s(9, 0.05f), a(11, 0.1f);
  for (int i = 0; i < 50; ++i) wrong.add(i / 10, i % 10, s.data(), a.data(), s.data());
  g_mismatched_bag = (g_dir / "mismatched.bag").string();
  modex::ros_bridge::writeTransitionBag(g_mismatched_bag, wrong);

  ros::service::waitForService("/planner/plan", ros::Duration(60));
  ros::service::waitForService("/trainer/train", ros::Duration(60));
  for (int i = 0; i < 100 && currentTips().empty(); ++i) ros::WallDuration(0.1).sleep();
  const int rc = RUN_ALL_TESTS();
  ros::shutdown();
  std::error_code ec;
  fs::remove_all(g_dir, ec);
  return rc;
}

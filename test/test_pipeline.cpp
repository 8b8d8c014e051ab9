// rostest: explorer_node -> transitions -> trainer_node, as a user runs it.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <rosbag/bag.h>

#include <filesystem>
#include <future>
#include <mutex>

#include "modex/FineTuneModel.h"
#include "modex/TrainModel.h"
#include "modex/TrainProgress.h"
#include "modex/Transition.h"
#include "modex/learn/internal_model.h"

namespace fs = std::filesystem;

namespace {
std::mutex g_mutex;
std::vector<modex::Transition> g_transitions;
int g_progress = 0;
fs::path g_dir;

modex::TrainModel trainRequest(const std::string& output) {
  modex::TrainModel t;
  t.request.kind = "forward";
  t.request.output = output;
  t.request.epochs = 3;
  t.request.hidden = {32, 32};
  return t;
}

bool callTrain(modex::TrainModel& t) {
  ros::ServiceClient c = ros::NodeHandle().serviceClient<modex::TrainModel>("/trainer/train");
  EXPECT_TRUE(c.waitForExistence(ros::Duration(30)));
  return c.call(t);
}
}  // namespace

TEST(Pipeline, ExplorationThroughRosFeedsTheTrainerFromTheTopic) {
  // the trainer collects from the topic while the explorer runs (it waits for both subscribers)
  auto training = std::async(std::launch::async, [] {
    modex::TrainModel t = trainRequest((g_dir / "from_topic.modex").string());
    t.request.topic = "/hand/transitions";
    t.request.collect_timeout = 4.0;
    const bool called = callTrain(t);
    return std::make_pair(called, t.response);
  });
  ASSERT_EQ(training.wait_for(std::chrono::seconds(200)), std::future_status::ready);
  const auto [called, res] = training.get();
  ASSERT_TRUE(called);
  ASSERT_TRUE(res.success) << res.message;
  EXPECT_EQ(res.epochs_run, 3);
  auto model = modex::learn::loadModel((g_dir / "from_topic.modex").string());
  EXPECT_EQ(model.info().hand, "robotiq");
  EXPECT_EQ(model.info().provenance["transitions"], 400);
  EXPECT_EQ(model.info().provenance["topic"], "/hand/transitions");

  std::lock_guard<std::mutex> lock(g_mutex);
  ASSERT_EQ(g_transitions.size(), 400u);
  for (size_t i = 0; i < g_transitions.size(); ++i) {
    const auto& t = g_transitions[i];
    EXPECT_EQ(t.hand, "robotiq");
    EXPECT_EQ(t.setting, "sequential");
    EXPECT_EQ(t.state.size(), 9u);
    EXPECT_EQ(t.action.size(), 11u);
    EXPECT_EQ(t.episode, static_cast<int>(i / 50));
    EXPECT_EQ(t.step, static_cast<int>(i % 50));
    if (t.step > 0) EXPECT_EQ(t.state, g_transitions[i - 1].next_state) << "transition " << i;
  }
  EXPECT_GE(g_progress, 3);
}

TEST(Pipeline, TrainsFromABagAndFineTunes) {
  const std::string bag = (g_dir / "explored.bag").string();
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    ASSERT_EQ(g_transitions.size(), 400u);
    rosbag::Bag b(bag, rosbag::bagmode::Write);
    for (const auto& t : g_transitions) b.write("/hand/transitions", ros::Time(1) + ros::Duration(t.step * 0.01 + t.episode), t);
  }
  modex::TrainModel t = trainRequest((g_dir / "from_bag.modex").string());
  t.request.bags = {bag};
  ASSERT_TRUE(callTrain(t));
  ASSERT_TRUE(t.response.success) << t.response.message;

  modex::FineTuneModel f;
  f.request.model = (g_dir / "from_bag.modex").string();
  f.request.bags = {bag};
  f.request.samples = 250;
  f.request.eval_samples = 100;
  f.request.epochs = 5;
  f.request.output = (g_dir / "tuned.modex").string();
  ros::ServiceClient fc = ros::NodeHandle().serviceClient<modex::FineTuneModel>("/trainer/fine_tune");
  ASSERT_TRUE(fc.call(f));
  ASSERT_TRUE(f.response.success) << f.response.message;
  EXPECT_LT(f.response.error_after, f.response.error_before);
  EXPECT_TRUE(modex::learn::loadModel(f.request.output).info().training["fine_tune"].get<bool>());
}

TEST(Pipeline, BadTrainingRequestsFailWithAReasonAndTheNodeKeepsServing) {
  auto expectFailure = [](modex::TrainModel t, const std::string& words) {
    ASSERT_TRUE(callTrain(t));
    EXPECT_FALSE(t.response.success);
    EXPECT_NE(t.response.message.find(words), std::string::npos) << t.response.message;
  };
  modex::TrainModel t = trainRequest((g_dir / "x.modex").string());
  t.request.bags = {(g_dir / "missing.bag").string()};
  expectFailure(t, "missing.bag");
  t.request.output = "/no/such/folder/x.modex";
  expectFailure(t, "/no/such/folder");
  t.request.output = (g_dir / "x.modex").string();
  t.request.kind = "sideways";
  expectFailure(t, "sideways");
  t.request.kind = "forward";
  t.request.bags.clear();
  expectFailure(t, "bags or a topic");
  EXPECT_FALSE(fs::exists(g_dir / "x.modex")) << "no partial model after a failure";
  modex::FineTuneModel f;
  f.request.model = (g_dir / "nope.modex").string();
  f.request.output = (g_dir / "y.modex").string();
  ASSERT_TRUE(ros::NodeHandle().serviceClient<modex::FineTuneModel>("/trainer/fine_tune").call(f));
  EXPECT_FALSE(f.response.success);
  EXPECT_NE(f.response.message.find("nope.modex"), std::string::npos);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_pipeline");
  ros::NodeHandle nh;
  g_dir = fs::temp_directory_path() / ("modex_pipeline_" + std::to_string(::getpid()));
  fs::create_directories(g_dir);
  const boost::function<void(const modex::Transition::ConstPtr&)> on_transition = [](const auto& t) {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_transitions.push_back(*t);
  };
  const boost::function<void(const modex::TrainProgress::ConstPtr&)> on_progress = [](const auto&) {
    std::lock_guard<std::mutex> lock(g_mutex);
    ++g_progress;
  };
  ros::Subscriber a = nh.subscribe<modex::Transition>("/hand/transitions", 1000, on_transition);
  ros::Subscriber b = nh.subscribe<modex::TrainProgress>("/trainer/progress", 100, on_progress);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  // The tests run in file order; the first waits for the explorer to finish.
  const int rc = RUN_ALL_TESTS();
  ros::shutdown();
  return rc;
}

// real_inhand_rehearsal_node: the paper's real-world in-hand experiment as one
// run (issue 15, docs/real_inhand.md), driving the same nodes a real XHAND setup
// runs: the hand (sim_hand_node with an object scene, in lockstep), the camera and
// the tag tracker, planner_node's ~rotate and trainer_node's ~train.
//   1. exploration: episodes of uniform random joint targets (~rotate with
//      random_actions) until ~explore_seconds of hand time (the paper: 20 minutes);
//   2. the hand model: a forward model over the 12 joint positions, trained on the
//      exploration's joint transitions (trainer_node kind forward);
//   3. online learning: the object model (trainer_node kind inhand, ~method over
//      the hand model, warm-started) trained on every seen transition so far, then
//      ~iteration_rollouts MPC rollouts to random targets in [0, 90] degrees,
//      until ~online_seconds of rollouts (the paper: 30 minutes);
//   4. evaluation: ~eval_targets random targets, success within 3 degrees by the
//      tracker (what the planner saw) and by ground truth (the scene's object pose,
//      /hand/object_truth, read here only), one CSV row each to ~csv.
// Every episode's transitions go to their own bags in ~run_dir (explore_NNNN*.bag,
// online_NNNN.bag) and the phase counters to ~run_dir/progress.json after each
// episode: killed, the node resumes where it stopped. Ends (and so the launch)
// when the evaluation is written (~evaluation NAME: a finished run's model evaluated
// again, under its own counter). Before each episode it waits (~scene_wait, 60 s)
// for the tracker's state of an image of the reset scene (~object_topic, default
// /tag_tracker/<object>/state): a camera slow to come up delays the run, not ends it.
#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>

#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>

#include "modex/ObjectState.h"
#include "modex/ResetHand.h"
#include "modex/Rotate.h"
#include "modex/TrainModel.h"
#include "modex/Transition.h"
#include "modex/core/error.h"
#include "modex/core/rotation_task.h"
#include "modex/ros/rehearsal_run.h"
#include "modex/ros/transition_bag.h"

namespace fs = std::filesystem;

namespace modex {

class Rehearsal {
 public:
  Rehearsal(ros::NodeHandle& nh, ros::NodeHandle& pnh) : nh_(nh) {
    run_dir_ = pnh.param<std::string>("run_dir", "");
    if (run_dir_.empty()) throw Error("~run_dir is required: the folder for the run's bags, models and progress");
    fs::create_directories(run_dir_);
    object_ = pnh.param<std::string>("object", "cube");
    explore_seconds_ = pnh.param("explore_seconds", 1200.0);
    online_seconds_ = pnh.param("online_seconds", 1800.0);
    episode_steps_ = pnh.param("episode_steps", 50);
    rollout_steps_ = pnh.param("rollout_steps", 50);
    iteration_rollouts_ = pnh.param("iteration_rollouts", 10);
    eval_targets_ = pnh.param("eval_targets", 10);
    hand_epochs_ = pnh.param("hand_epochs", 30);
    object_epochs_ = pnh.param("object_epochs", 30);
    method_ = pnh.param<std::string>("method", "ours");
    csv_ = pnh.param<std::string>("csv", (fs::path(run_dir_) / "real_inhand.csv").string());
    seed_ = static_cast<std::uint64_t>(pnh.param("seed", 0));
    max_target_deg_ = pnh.param("max_target_deg", 90.0);
    period_ = pnh.param("period", 0.1);
    scene_wait_ = pnh.param("scene_wait", 60.0);
    // a name: the run's model evaluated again under it (its own counter in progress.json, so a
    // finished run is evaluated anew, e.g. with other planner settings; resumable as the first)
    evaluation_ = pnh.param<std::string>("evaluation", "");
    if (!(explore_seconds_ > 0) || !(online_seconds_ >= 0) || episode_steps_ < 1 || rollout_steps_ < 1 ||
        iteration_rollouts_ < 1 || eval_targets_ < 0 || hand_epochs_ < 1 || object_epochs_ < 1 ||
        !(max_target_deg_ >= 0 && max_target_deg_ < 180) || !(period_ > 0) || !(scene_wait_ > 0)) {
      throw Error("rehearsal parameters out of range: ~explore_seconds > 0, ~online_seconds >= 0, ~episode_steps, "
                  "~rollout_steps, ~iteration_rollouts, ~hand_epochs, ~object_epochs >= 1, ~eval_targets >= 0, "
                  "~max_target_deg in [0, 180), ~period > 0, ~scene_wait > 0");
    }
    pairs_sub_ = nh_.subscribe("/planner/rotate_transitions", 1000, &Rehearsal::onPair, this);
    hand_sub_ = nh_.subscribe("/planner/rotate_hand_transitions", 1000, &Rehearsal::onHandPair, this);
    truth_sub_ = nh_.subscribe("/hand/object_truth", 10, &Rehearsal::onTruth, this);
    tracker_sub_ = nh_.subscribe(pnh.param<std::string>("object_topic", "/tag_tracker/" + object_ + "/state"), 10,
                                 &Rehearsal::onTracked, this);
    reset_ = nh_.serviceClient<modex::ResetHand>("/hand/reset");
    rotate_ = nh_.serviceClient<modex::Rotate>("/planner/rotate");
    train_ = nh_.serviceClient<modex::TrainModel>("/trainer/train");
    // a run folder whose exploration a new run starts from (its explore bags, joint hand model
    // and exploration counters: they do not depend on the planner), so that only the online
    // phase and the evaluation run; ignored once this run has a progress file
    const std::string from = pnh.param<std::string>("exploration_from", "");
    if (!from.empty() && !fs::exists(fs::path(run_dir_) / "progress.json")) copyExploration(from);
    loadProgress();
  }

  void copyExploration(const std::string& from) {
    const fs::path src(from), dst(run_dir_);
    if (fs::exists(src) && fs::equivalent(src, dst)) throw Error("~exploration_from is the run itself: " + from);
    nlohmann::json p;
    try {
      std::ifstream in(src / "progress.json");
      if (!in) throw Error("no progress.json");
      in >> p;
    } catch (const std::exception& e) {
      throw Error("~exploration_from " + from + " is not a rehearsal run (" + e.what() + ")");
    }
    if (p.value("object", std::string()) != object_) {
      throw Error("~exploration_from " + from + " is a run of the " + p.value("object", std::string("?")) +
                  ", not the " + object_);
    }
    const bool has_hand_model = fs::exists(src / "hand_model.modex");
    if (p.value("explore_steps", 0) * period_ < explore_seconds_ || !has_hand_model) {
      throw Error("~exploration_from " + from + " has not finished its exploration (" +
                  std::to_string(p.value("explore_steps", 0)) + " steps, a hand model: " +
                  (has_hand_model ? "yes" : "no") + ")");
    }
    int bags = 0;
    for (const auto& e : fs::directory_iterator(src)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("explore_", 0) == 0 && e.path().extension() == ".bag") {
        fs::copy_file(e.path(), dst / name, fs::copy_options::overwrite_existing);
        ++bags;
      }
    }
    fs::copy_file(src / "hand_model.modex", dst / "hand_model.modex", fs::copy_options::overwrite_existing);
    progress_ = nlohmann::json::object();
    for (const char* key : {"explore_episodes", "explore_steps", "explore_transitions"}) progress_[key] = p[key];
    saveProgress();  // last: a copy cut short leaves no progress file and is made again
    ROS_INFO("rehearsal: the exploration of %s copied (%d bags, %d steps, the hand model)", from.c_str(), bags,
             p.value("explore_steps", 0));
  }

  void run() {
    for (auto* c : {&reset_, &rotate_, &train_}) {
      if (!c->waitForExistence(ros::Duration(60))) throw Error("service " + c->getService() + " is not up after 60 s");
    }
    waitForTransitionPublishers();
    explore();
    const std::string hand_model = (fs::path(run_dir_) / "hand_model.modex").string();
    if (!fs::exists(hand_model)) {
      modex::TrainModel t;
      t.request.kind = "forward";
      t.request.bags = ros_bridge::runBags(run_dir_, "explore_hand_");
      t.request.output = hand_model;
      t.request.epochs = hand_epochs_;
      callTrain(t, "the hand model");
    }
    const std::string object_model = (fs::path(run_dir_) / "object_model.modex").string();
    while (true) {
      if (progress_.value("trained_after_rollouts", -1) != progress_.value("rollouts", 0)) {
        modex::TrainModel t;
        t.request.kind = "inhand";
        t.request.method = method_;
        t.request.hand_model = hand_model;
        t.request.task = "rotate_" + object_;
        t.request.bags = ros_bridge::objectModelBags(run_dir_);
        t.request.output = object_model;
        t.request.epochs = object_epochs_;
        callTrain(t, "the object model");
        progress_["trained_after_rollouts"] = progress_.value("rollouts", 0);
        saveProgress();
      }
      // the model just trained, or on a resume after a training the run's last one: either
      // way the planner must be told before the rollouts (it starts with none)
      ros::param::set("/planner/rotate_model", object_model);
      if (progress_.value("online_steps", 0) * period_ >= online_seconds_) break;
      for (int k = 0; k < iteration_rollouts_ && progress_.value("online_steps", 0) * period_ < online_seconds_; ++k) {
        const int r = progress_.value("rollouts", 0);
        const modex::Rotate::Response res = episode(1000 + r, false, rollout_steps_, target(r), "online_" + pad(r));
        progress_["rollouts"] = r + 1;
        progress_["online_steps"] = progress_.value("online_steps", 0) + res.steps;
        ROS_INFO("rehearsal: rollout %d (%.1f of %.0f min): %s", r, progress_.value("online_steps", 0) * period_ / 60,
                 online_seconds_ / 60, res.message.c_str());
        saveProgress();
      }
    }
    ros::param::set("/planner/rotate_model", object_model);
    evaluate();
  }

 private:
  // explore_0003 -> explore_hand_0003.bag
  static std::string handBagName(const std::string& name) {
    return name.substr(0, name.find('_')) + "_hand_" + name.substr(name.find('_') + 1) + ".bag";
  }

  static std::string pad(int k) {
    char b[16];
    std::snprintf(b, sizeof b, "%04d", k);
    return b;
  }

  // The r-th target, reproducible from the seed: uniform in [0, ~max_target_deg].
  double target(int r) const {
    std::mt19937_64 rng(seed_ * 1000003ULL + static_cast<std::uint64_t>(r));
    return std::uniform_real_distribution<double>(0, max_target_deg_ * M_PI / 180)(rng);
  }

  void onPair(const modex::Transition::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    pairs_.push_back(*m);
  }
  void onHandPair(const modex::Transition::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    hand_pairs_.push_back(*m);
  }
  void onTracked(const modex::ObjectState::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    tracked_stamp_ = m->header.stamp;
  }
  void onTruth(const geometry_msgs::PoseStamped::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    truth_ = *m;
    have_truth_ = true;
  }

  Eigen::Isometry3d truth() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!have_truth_) throw Error("no ground truth on /hand/object_truth (the rehearsal needs the simulated scene)");
    const auto& p = truth_.pose;
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = Eigen::Quaterniond(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
                     .normalized().toRotationMatrix();
    t.translation() << p.position.x, p.position.y, p.position.z;
    return t;
  }

  // Some of a rotation's published transitions never reached this node.
  struct TransitionsLost : Error {
    using Error::Error;
  };

  // A message published before a subscriber's link to planner_node is up is lost (seen on a
  // machine loaded by two other jobs: the first episode got 48 of its 50 transitions), so the
  // first episode waits for both links. The link counts before its handshake ends, so an
  // episode that still comes up short is run again once from the same reset: the run keeps
  // every transition of every episode it saves.
  void waitForTransitionPublishers() {
    const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(scene_wait_);
    for (const ros::Subscriber* s : {&pairs_sub_, &hand_sub_}) {
      while (s->getNumPublishers() == 0) {
        if (!ros::ok()) throw Error("shutting down");
        if (ros::WallTime::now() > give_up) {
          throw Error("nothing publishes " + s->getTopic() + " within " + std::to_string(static_cast<int>(scene_wait_)) +
                      " s (~scene_wait): is planner_node running?");
        }
        ros::WallDuration(0.01).sleep();
      }
    }
    ros::WallDuration(0.5).sleep();  // the handshakes of the links just made
  }

  modex::Rotate::Response episode(std::uint64_t seed, bool random, int steps, double rotation, const std::string& name,
                                  Eigen::Isometry3d* before = nullptr, Eigen::Isometry3d* after = nullptr) {
    try {
      return episodeOnce(seed, random, steps, rotation, name, before, after);
    } catch (const TransitionsLost& e) {
      ROS_WARN("rehearsal: %s; running the episode again from the same reset", e.what());
      return episodeOnce(seed, random, steps, rotation, name, before, after);
    }
  }

  // One episode: reset, ~rotate, its transitions into bags named `name`; returns the response.
  modex::Rotate::Response episodeOnce(std::uint64_t seed, bool random, int steps, double rotation,
                                      const std::string& name, Eigen::Isometry3d* before, Eigen::Isometry3d* after) {
    modex::ResetHand reset;
    reset.request.seed = seed;
    if (!reset_.call(reset) || !reset.response.success) {
      throw Error("the hand's reset failed: " + reset.response.message);
    }
    waitForTheResetScene(reset.response.state.header.stamp);
    if (before) *before = truth();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      pairs_.clear();
      hand_pairs_.clear();
    }
    modex::Rotate rot;
    rot.request.rotation = rotation;
    rot.request.max_steps = steps;
    rot.request.random_actions = random;
    rot.request.seed = seed;
    const bool called = rotate_.call(rot);
    if (!called || !rot.response.success) {
      // the rollout stopped (the hand faulted, the tag never came, ...): keep what it gathered
      ros::WallDuration(0.5).sleep();
      if (!name.empty()) {  // under a name of its own: a resumed run repeats the episode
        std::lock_guard<std::mutex> lock(mutex_);
        write(pairs_, name + "_partial.bag");
        if (random) write(hand_pairs_, handBagName(name + "_partial"));
      }
      throw Error(!called ? "the planner's rotate service failed (data so far kept in " + run_dir_ + ")"
                          : "the rotation stopped: " + rot.response.message + " (data so far kept in " + run_dir_ + ")");
    }
    // every published transition, before they are written (a loaded machine can take a
    // while to deliver a rollout's 100: 5 s once fell short beside a build)
    constexpr double kDeliverySeconds = 30.0;
    const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(kDeliverySeconds);
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (static_cast<int>(pairs_.size()) >= rot.response.transitions &&
            static_cast<int>(hand_pairs_.size()) >= rot.response.hand_transitions) break;
        if (ros::WallTime::now() > give_up) {
          throw TransitionsLost("the rotation's transitions did not all arrive within " +
                              std::to_string(static_cast<int>(kDeliverySeconds)) + " s: " + std::to_string(pairs_.size()) +
                      " of " + std::to_string(rot.response.transitions) + " object pairs, " +
                      std::to_string(hand_pairs_.size()) + " of " + std::to_string(rot.response.hand_transitions) +
                      " hand transitions");
        }
      }
      ros::WallDuration(0.01).sleep();
    }
    ros::WallDuration(0.2).sleep();
    if (after) *after = truth();
    if (!name.empty()) {
      std::lock_guard<std::mutex> lock(mutex_);
      write(pairs_, name + ".bag");
      if (random) write(hand_pairs_, handBagName(name));
    }
    return rot.response;
  }

  // Until the tracker has seen an image of the reset scene (stamped at or after the reset's
  // state; lockstep stamps are the scene's monotonic clock) and the truth is the reset pose.
  // A fixed pause raced the camera's start: on a slow machine the first ~rotate found no
  // object state and the run ended.
  void waitForTheResetScene(const ros::Time& reset_stamp) {
    const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(scene_wait_);
    while (ros::ok()) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (tracked_stamp_ >= reset_stamp && have_truth_ && truth_.header.stamp >= reset_stamp) return;
      }
      if (ros::WallTime::now() > give_up) {
        std::lock_guard<std::mutex> lock(mutex_);
        throw Error(tracked_stamp_.isZero() ? "no tracker state on " + tracker_sub_.getTopic() + " within " +
                                                  std::to_string(static_cast<int>(scene_wait_)) +
                                                  " s (~scene_wait) of the reset: is the camera publishing, the tag "
                                                  "tracker running?"
                                            : "the tracker saw no image of the reset scene on " +
                                                  tracker_sub_.getTopic() + " within " +
                                                  std::to_string(static_cast<int>(scene_wait_)) + " s (~scene_wait)");
      }
      ros::WallDuration(0.01).sleep();
    }
    throw Error("shutting down");
  }

  void write(const std::vector<modex::Transition>& msgs, const std::string& file) {
    if (msgs.empty()) return;
    TransitionSet d;
    for (const auto& m : msgs) ros_bridge::appendMessage(m, &d, file);
    const fs::path path = fs::path(run_dir_) / file, tmp = path.string() + ".tmp";
    ros_bridge::writeTransitionBag(tmp.string(), d);
    fs::rename(tmp, path);  // a killed run never leaves half a bag under the real name
  }

  void explore() {
    const int target_steps = static_cast<int>(std::ceil(explore_seconds_ / period_));
    while (progress_.value("explore_steps", 0) < target_steps && ros::ok()) {
      const int e = progress_.value("explore_episodes", 0);
      const int steps = std::min(episode_steps_, target_steps - progress_.value("explore_steps", 0));
      const modex::Rotate::Response r = episode(e, true, steps, 0.0, "explore_" + pad(e));
      progress_["explore_episodes"] = e + 1;
      progress_["explore_steps"] = progress_.value("explore_steps", 0) + r.steps;
      progress_["explore_transitions"] = progress_.value("explore_transitions", 0) + r.transitions;
      if (e % 10 == 0) {
        ROS_INFO("rehearsal: exploration episode %d, %.1f of %.0f min, %d object transitions", e,
                 progress_.value("explore_steps", 0) * period_ / 60, explore_seconds_ / 60,
                 progress_.value("explore_transitions", 0));
      }
      saveProgress();
    }
  }

  void callTrain(modex::TrainModel& t, const std::string& what) {
    ROS_INFO("rehearsal: training %s on %zu bags", what.c_str(), t.request.bags.size());
    if (t.request.bags.empty()) throw Error("no data to train " + what + " on");
    if (!train_.call(t)) throw Error("the trainer's train service failed for " + what);
    if (!t.response.success) throw Error("training " + what + " failed: " + t.response.message);
    ROS_INFO("rehearsal: %s", t.response.message.c_str());
  }

  void evaluate() {
    const bool fresh = !fs::exists(csv_) || fs::file_size(csv_) == 0;
    std::ofstream out(csv_, std::ios::app);
    if (!out) throw Error("cannot write " + csv_);
    if (fresh) {
      out << "object,method,trial,target_deg,tracker_rotation_deg,truth_rotation_deg,tracker_error_deg,"
             "truth_error_deg,success_tracker,success_truth,steps,held_steps,explore_minutes,online_minutes,"
             "explore_transitions,online_rollouts,ms_per_step_median,seed\n";
    }
    int ok_tracker = 0, ok_truth = 0;
    const std::string suffix = evaluation_.empty() ? "" : "@" + evaluation_;
    const std::string evaluated = "evaluated" + suffix, after_steps = "evaluated_after_steps" + suffix;
    // an evaluation belongs to the model it tested: a run resumed with a larger online
    // budget learns on and is evaluated again (new rows, the old ones kept)
    if (progress_.value(after_steps, -1) != progress_.value("online_steps", 0)) {
      progress_[evaluated] = 0;
      progress_[after_steps] = progress_.value("online_steps", 0);
    }
    if (!evaluation_.empty()) ROS_INFO("rehearsal: evaluation '%s'", evaluation_.c_str());
    for (int k = progress_.value(evaluated, 0); k < eval_targets_ && ros::ok(); ++k) {
      const double goal = target(100000 + k);
      Eigen::Isometry3d before, after;
      const modex::Rotate::Response r = episode(5000 + k, false, rollout_steps_, goal, "", &before, &after);
      const double tracked = angleDifference(r.final_yaw, r.start_yaw);
      const double truth = rotationAboutOwnZ(before, after);
      const double tracker_err = angleDifference(tracked, goal), truth_err = angleDifference(truth, goal);
      std::vector<double> ms(r.step_ms.begin(), r.step_ms.end());
      std::sort(ms.begin(), ms.end());
      const double median = ms.empty() ? 0 : ms[ms.size() / 2];
      auto deg = [](double x) { return x * 180 / M_PI; };
      const bool s_tr = std::abs(tracker_err) <= kRotationSuccessRad, s_gt = std::abs(truth_err) <= kRotationSuccessRad;
      char line[512];
      std::snprintf(line, sizeof line, "%s,%s,%d,%.2f,%.2f,%.2f,%.2f,%.2f,%d,%d,%d,%d,%.1f,%.1f,%d,%d,%.1f,%llu\n",
                    object_.c_str(), method_.c_str(), k, deg(goal), deg(tracked), deg(truth), deg(tracker_err),
                    deg(truth_err), s_tr ? 1 : 0, s_gt ? 1 : 0, r.steps, r.held_steps,
                    progress_.value("explore_steps", 0) * period_ / 60, progress_.value("online_steps", 0) * period_ / 60,
                    progress_.value("explore_transitions", 0), progress_.value("rollouts", 0), median,
                    static_cast<unsigned long long>(seed_));
      out << line;
      out.flush();
      ok_tracker += s_tr;
      ok_truth += s_gt;
      ROS_INFO("rehearsal: target %d: %.1f deg; tracker %.1f, truth %.1f: %s / %s", k, deg(goal), deg(tracked),
               deg(truth), s_tr ? "solved" : "missed", s_gt ? "solved" : "missed");
      progress_[evaluated] = k + 1;
      saveProgress();
    }
    ROS_INFO("rehearsal: %s done: %d/%d by the tracker, %d/%d by ground truth (this call's trials), %s", object_.c_str(),
             ok_tracker, eval_targets_, ok_truth, eval_targets_, csv_.c_str());
  }

  void loadProgress() {
    const fs::path p = fs::path(run_dir_) / "progress.json";
    progress_ = nlohmann::json::object();
    if (!fs::exists(p)) return;
    try {
      std::ifstream in(p);
      in >> progress_;
    } catch (const std::exception& e) {
      throw Error(p.string() + " is not a rehearsal's progress file (" + e.what() + "): move it away to start again");
    }
    if (progress_.value("object", object_) != object_) {
      throw Error(run_dir_ + " is a run of the " + progress_.value("object", std::string()) + ", not the " + object_);
    }
  }

  void saveProgress() {
    progress_["object"] = object_;
    const fs::path p = fs::path(run_dir_) / "progress.json", tmp = p.string() + ".tmp";
    {
      std::ofstream out(tmp);
      out << progress_.dump(1) << "\n";
    }
    fs::rename(tmp, p);
  }

  ros::NodeHandle nh_;
  std::string run_dir_, object_, method_, csv_, evaluation_;
  double explore_seconds_, online_seconds_, max_target_deg_, period_, scene_wait_;
  int episode_steps_, rollout_steps_, iteration_rollouts_, eval_targets_, hand_epochs_, object_epochs_;
  std::uint64_t seed_;
  nlohmann::json progress_;
  std::mutex mutex_;
  std::vector<modex::Transition> pairs_, hand_pairs_;
  geometry_msgs::PoseStamped truth_;
  bool have_truth_ = false;
  ros::Time tracked_stamp_;  // the tracker's latest state's image stamp
  ros::Subscriber pairs_sub_, hand_sub_, truth_sub_, tracker_sub_;
  ros::ServiceClient reset_, rotate_, train_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "real_inhand_rehearsal");
  ros::NodeHandle nh, pnh("~");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  try {
    modex::Rehearsal r(nh, pnh);
    r.run();
  } catch (const std::exception& e) {
    ROS_FATAL("real_inhand_rehearsal: %s", e.what());
    return 1;
  }
  return 0;
}

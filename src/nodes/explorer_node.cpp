// explorer_node: random exploration through the hand interface, against any
// hand node (sim or real). Publishes each transition as a modex/Transition on
// `transitions`, so `rosbag record` captures a self-describing data set.
//   - if the hand serves `step` (a sim in lockstep mode), each transition is
//     one exact step (and sequential episodes start from `reset`);
//   - otherwise (a real hand, a realtime sim) it publishes the command, waits
//     the setting's skip time, and takes the newest state.
// Parameters: ~setting, ~transitions, ~episode_length (50), ~seed,
// ~wait_for_subscribers (transitions is not published before that many
// subscribers are there, so a recorder misses nothing).
#include <ros/ros.h>

#include <mutex>
#include <random>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/ResetHand.h"
#include "modex/StepHand.h"
#include "modex/Transition.h"
#include "modex/core/hand_description.h"
#include "modex/ros/conversions.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "explorer");
  ros::NodeHandle nh, pnh("~");
  const std::string setting_name = pnh.param<std::string>("setting", "sequential");
  modex::Setting setting;
  try {
    setting = modex::parseSetting(setting_name);
  } catch (const std::exception& e) {
    ROS_FATAL("explorer: parameter ~setting: %s", e.what());
    return 1;
  }
  const int total = pnh.param("transitions", 1000);
  const int episode_length = pnh.param("episode_length", 50);
  const int wait_subscribers = pnh.param("wait_for_subscribers", 0);
  std::mt19937_64 rng(static_cast<std::uint64_t>(pnh.param("seed", 0)));
  if (total <= 0 || episode_length <= 0) {
    ROS_FATAL("explorer: ~transitions and ~episode_length must be > 0");
    return 1;
  }

  ros::ServiceClient info_client = nh.serviceClient<modex::GetHandInfo>("get_info");
  modex::GetHandInfo info;
  if (!info_client.waitForExistence(ros::Duration(30)) || !info_client.call(info)) {
    ROS_FATAL("explorer: no hand answered %s", info_client.getService().c_str());
    return 1;
  }
  const auto& hand = info.response;
  ros::ServiceClient step_client = nh.serviceClient<modex::StepHand>("step");
  ros::ServiceClient reset_client = nh.serviceClient<modex::ResetHand>("reset");
  bool lockstep = step_client.exists();
  if (lockstep) {  // a realtime sim serves step but refuses it
    modex::StepHand probe;
    probe.request.steps = 1;
    probe.request.setting = setting_name;
    lockstep = step_client.call(probe) && probe.response.success;
  }

  std::mutex state_mutex;
  modex::HandState latest;
  ros::Time latest_arrival;
  ros::Subscriber sub = nh.subscribe<modex::HandState>("state", 10, [&](const modex::HandState::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(state_mutex);
    latest = *m;
    latest_arrival = ros::Time::now();
  });
  ros::Publisher cmd_pub = nh.advertise<modex::HandCommand>("command", 10);
  ros::Publisher out = nh.advertise<modex::Transition>("transitions", 1000, false);
  ros::AsyncSpinner spinner(1);
  spinner.start();

  while (ros::ok() && static_cast<int>(out.getNumSubscribers()) < wait_subscribers) ros::WallDuration(0.05).sleep();
  const int skip = setting == modex::Setting::kQuasiStatic ? hand.skip_frames_quasi_static : hand.skip_frames_sequential;
  const double settle = skip * hand.timestep;
  ROS_INFO("explorer: %d %s transitions on hand '%s' (%s)", total, setting_name.c_str(), hand.name.c_str(),
           lockstep ? "lockstep via step" : "timed, through command and state");

  auto current_state = [&](ros::Time newer_than) -> std::vector<float> {
    for (int i = 0; i < 2000 && ros::ok(); ++i) {
      {
        std::lock_guard<std::mutex> lock(state_mutex);
        if (latest_arrival > newer_than && !latest.fingertips.empty()) {
          const Eigen::VectorXd v = modex::ros_bridge::fingertipVector(latest);
          return std::vector<float>(v.data(), v.data() + v.size());
        }
      }
      ros::WallDuration(0.001).sleep();
    }
    return {};
  };
  auto to_floats = [](const modex::HandState& s) {
    const Eigen::VectorXd v = modex::ros_bridge::fingertipVector(s);
    return std::vector<float>(v.data(), v.data() + v.size());
  };

  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  int done = 0;
  for (int episode = 0; done < total && ros::ok(); ++episode) {
    std::vector<float> state;
    if (lockstep) {
      modex::ResetHand r;
      r.request.seed = static_cast<std::uint64_t>(episode);
      if (setting == modex::Setting::kSequential && reset_client.call(r) && r.response.success) {
        state = to_floats(r.response.state);
      } else {
        modex::StepHand s;  // quasi-static chains go on from where the hand is
        s.request.steps = 1;
        s.request.setting = setting_name;
        if (!step_client.call(s) || !s.response.success) break;
        state = to_floats(s.response.state);
      }
    } else {
      state = current_state(ros::Time(0));
    }
    for (int t = 0; t < episode_length && done < total && ros::ok(); ++t) {
      modex::Transition tr;
      tr.header.stamp = ros::Time::now();
      tr.hand = hand.name;
      tr.setting = setting_name;
      tr.episode = episode;
      tr.step = t;
      std::vector<double> action(hand.action_dim);
      for (auto& a : action) a = uniform(rng);
      std::vector<float> next;
      if (lockstep) {
        modex::StepHand s;
        s.request.action = action;
        s.request.steps = 1;
        s.request.setting = setting_name;
        if (!step_client.call(s) || !s.response.success) {
          ROS_ERROR("explorer: step failed (%s); stopping", s.response.message.c_str());
          return 1;
        }
        next = to_floats(s.response.state);
      } else {
        modex::HandCommand cmd;
        cmd.header.stamp = ros::Time::now();
        cmd.action = action;
        cmd_pub.publish(cmd);
        ros::WallDuration(settle).sleep();
        next = current_state(ros::Time::now() - ros::Duration(settle * 0.1));
        if (next.empty()) {
          ROS_ERROR("explorer: the hand stopped publishing its state; stopping after %d transitions", done);
          return 1;
        }
      }
      tr.state = state;
      tr.action.assign(action.begin(), action.end());
      tr.next_state = next;
      out.publish(tr);
      state = next;
      if (++done % std::max(1, total / 10) == 0) ROS_INFO("explorer: %d/%d transitions", done, total);
    }
  }
  ros::WallDuration(0.5).sleep();  // let subscribers drain
  ROS_INFO("explorer: done, %d transitions published", done);
  return 0;
}

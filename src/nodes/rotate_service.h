// planner_node's ~rotate (modex/Rotate): the paper's real-world in-hand task on
// the XHAND, run exactly as it would run on the real hand. The hand state is the
// 12 joint positions of the hand's `state`; the object's state is only what the
// tag tracker publishes (modex/ObjectState: u, v, yaw, visible) for
// ~rotate_object (default cube) on ~rotate_object_topic (default
// /tag_tracker/<object>/state). MPC at the hand's 10 Hz through the in-hand model
// ~rotate_model (learn::InHandLearner over the "xhand" layout), the RotationCost.
// In lockstep each action is executed with the hand's `step` and the planner waits
// for the tracker's state of the image taken after it; otherwise it publishes
// `command` every control period. A lost tag or an object state older than
// ~rotate_max_pose_age (s, default 0.3) is never planned from: the planner holds
// (no new command) and counts the step, and ~rotate_max_held (20) held steps in a
// row end the call. Every executed step is published for rosbag:
// ~rotate_hand_transitions (12-d joints: the hand model's data) and, when the
// object was seen fresh before and after it, ~rotate_transitions (16-d).
#pragma once
#include <ros/ros.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <random>

#include "modex/HandState.h"
#include "modex/ObjectState.h"
#include "modex/Rotate.h"
#include "modex/core/file_version.h"
#include "modex/plan/inhand_planner.h"

namespace modex {

class RotateService {
 public:
  // `stop` is the node's ~stop flag; `busy` the node's one-motion-at-a-time lock.
  RotateService(ros::NodeHandle& pnh, ros::NodeHandle& hand_nh, std::atomic<bool>* stop, std::mutex* busy);
  bool onRotate(modex::Rotate::Request& req, modex::Rotate::Response& res);

 private:
  struct Seen {  // what the planner knows at one control step
    modex::HandState hand;
    modex::ObjectState object;
    bool fresh = false;  // the object visible and its state no older than ~rotate_max_pose_age
    bool hand_answered = true;  // a hand state newer than the one before the step came (else: stale)
    std::string why;     // when not fresh
  };
  void onHand(const modex::HandState::ConstPtr& msg);
  void onObject(const modex::ObjectState::ConstPtr& msg);
  plan::InHandMpc& mpc();  // loads ~rotate_model when it changed
  RotationCostConfig costParams() const;  // ~rotate_orientation_term, ~rotate_position_weight
  // The hand state newer than `after` and the tracker's latest state, waiting for
  // one taken no earlier than the hand's (lockstep: the image after the step).
  Seen observe(const ros::Time& after, bool lockstep);
  // Lockstep `step` (empty action: hold) or a published command; the hand state after it.
  void execute(const std::vector<double>& action, bool lockstep);

  ros::NodeHandle pnh_, hand_nh_;
  std::atomic<bool>* stop_;
  std::mutex* busy_;
  std::mutex mutex_;
  modex::HandState hand_;
  modex::ObjectState object_;
  bool have_hand_ = false, have_object_ = false;
  ros::WallTime object_arrival_;            // when the latest object state came (latency budget)
  ros::Time command_sent_;                  // realtime: the last command, until a hand state after it came
  std::vector<double>* state_latency_ = nullptr;  // where that latency goes (the running call's response)
  ros::Subscriber hand_sub_, object_sub_;
  ros::Publisher command_pub_, transitions_pub_, hand_transitions_pub_;
  ros::ServiceClient step_client_;
  modex::HandState last_step_state_;  // lockstep: the step's response
  FileVersion model_version_;  // of the file mpc_ was built on: a model retrained to the same path is loaded again
  std::unique_ptr<plan::InHandMpc> mpc_;
  int episode_ = 0, calls_ = 0;
  ros::ServiceServer server_;
};

}  // namespace modex

// planner_node's ~reorient (modex/Reorient): in-hand MPC through the learned
// in-hand model (~inhand_model) against a hand that serves the in-hand scene
// (sim_hand_node ~scene: object_state, reset, set_goal, step). In lockstep it
// executes with `step`; otherwise it publishes `command` and waits for an
// object state newer than the command, never acting on one older than
// ~inhand_max_state_age (s). Each executed transition is published on
// ~inhand_transitions (modex/Transition, 21-d states) for `rosbag record`, so
// trainer_node can learn the object model from the rollouts.
#pragma once
#include <ros/ros.h>

#include <atomic>
#include <memory>
#include <mutex>

#include "modex/InHandObjectState.h"
#include "modex/Reorient.h"
#include "modex/core/file_version.h"
#include "modex/plan/inhand_planner.h"

namespace modex {

class ReorientService {
 public:
  // `stop` is the node's ~stop flag; `busy` the node's one-motion-at-a-time lock.
  ReorientService(ros::NodeHandle& pnh, ros::NodeHandle& hand_nh, std::atomic<bool>* stop, std::mutex* busy);
  bool onReorient(modex::Reorient::Request& req, modex::Reorient::Response& res);

 private:
  void onObject(const modex::InHandObjectState::ConstPtr& msg);
  plan::InHandMpc& mpc();  // loads ~inhand_model when it changed
  modex::InHandObjectState latestObject(const ros::Time& newer_than, double wait_s);
  modex::InHandObjectState execute(const Eigen::VectorXd& action, double period_s);

  ros::NodeHandle pnh_, hand_nh_;
  std::atomic<bool>* stop_;
  std::mutex* busy_;
  std::mutex object_mutex_;
  modex::InHandObjectState object_;
  bool have_object_ = false;
  ros::Subscriber object_sub_;
  ros::Publisher command_pub_, transitions_pub_;
  ros::ServiceClient step_client_, reset_client_, goal_client_;
  FileVersion model_version_;  // of the file mpc_ was built on: a model retrained to the same path is loaded again
  std::unique_ptr<plan::InHandMpc> mpc_;
  int episode_ = 0;
  ros::ServiceServer server_;
};

}  // namespace modex

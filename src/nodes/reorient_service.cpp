#include "reorient_service.h"

#include "inhand_service_common.h"

#include <algorithm>
#include <cmath>

#include "modex/HandCommand.h"
#include "modex/ResetHand.h"
#include "modex/SetInHandGoal.h"
#include "modex/StepHand.h"
#include "modex/Transition.h"
#include "modex/core/error.h"
#include "modex/core/input_checks.h"

namespace modex {

namespace {
Eigen::VectorXd stateOf(const modex::InHandObjectState& o) {
  if (o.state.size() != static_cast<size_t>(kInHandStateDim)) {
    throw Error("the hand's object_state carries " + std::to_string(o.state.size()) +
                " state values, expected 21 (is the hand serving an in-hand scene?)");
  }
  Eigen::VectorXd s = Eigen::Map<const Eigen::VectorXd>(o.state.data(), kInHandStateDim);
  if (!s.allFinite()) throw Error("the hand's object_state has non-finite values");
  return s;
}
Eigen::Vector3d vec(const geometry_msgs::Point& p) { return {p.x, p.y, p.z}; }
Eigen::Vector3d vec(const geometry_msgs::Vector3& p) { return {p.x, p.y, p.z}; }
}  // namespace

ReorientService::ReorientService(ros::NodeHandle& pnh, ros::NodeHandle& hand_nh, std::atomic<bool>* stop,
                                 std::mutex* busy)
    : pnh_(pnh), hand_nh_(hand_nh), stop_(stop), busy_(busy) {
  object_sub_ = hand_nh_.subscribe("object_state", 10, &ReorientService::onObject, this);
  command_pub_ = hand_nh_.advertise<modex::HandCommand>("command", 10);
  transitions_pub_ = pnh_.advertise<modex::Transition>("inhand_transitions", 200);
  step_client_ = hand_nh_.serviceClient<modex::StepHand>("step");
  reset_client_ = hand_nh_.serviceClient<modex::ResetHand>("reset");
  goal_client_ = hand_nh_.serviceClient<modex::SetInHandGoal>("set_goal");
  server_ = pnh_.advertiseService("reorient", &ReorientService::onReorient, this);
}

void ReorientService::onObject(const modex::InHandObjectState::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(object_mutex_);
  object_ = *msg;
  have_object_ = true;
}

plan::InHandMpc& ReorientService::mpc() {
  const std::string path = pnh_.param<std::string>("inhand_model", "");
  if (path.empty()) throw Error("no in-hand model: set ~inhand_model to a model file (modex eval inhand, trainer_node)");
  const FileVersion version = FileVersion::of(path);
  if (version != model_version_ || !mpc_) {
    mpc_.reset();
    auto model = loadCheckedInHandModel(path, "~inhand_model");
    if (model->info.hand != "myohand") {
      throw Error("~inhand_model " + quotedValue(path) + " is a " + model->info.hand + " in-hand model (task " +
                  model->info.task + "); ~reorient needs a MyoHand one (an XHAND rotation model is ~rotate's)");
    }
    const plan::PlannerConfig cfg = inhandPlannerParams(pnh_, "inhand", plan::inhandPlannerConfig().samples);
    // all cores by default, as ~threads: the node pins torch and OpenBLAS to one thread
    const int threads = plan::checkedThreads(pnh_.param("inhand_threads", plan::hardwareThreads()), "~inhand_threads");
    mpc_ = std::make_unique<plan::InHandMpc>(model, cfg, plan::InHandCostConfig{}, threads);
    ROS_INFO("planner_node: ~inhand_model %s loaded", path.c_str());
    model_version_ = version;
  }
  return *mpc_;
}

modex::InHandObjectState ReorientService::latestObject(const ros::Time& newer_than, double wait_s) {
  const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(wait_s);
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(object_mutex_);
      if (have_object_ && (newer_than.isZero() || object_.header.stamp > newer_than)) return object_;
    }
    if (ros::WallTime::now() > give_up) {
      throw Error("no fresh object state on " + object_sub_.getTopic() + " within " + number(wait_s) +
                  " s: holding (the hand stopped publishing, or it serves no in-hand scene)");
    }
    ros::WallDuration(0.002).sleep();
  }
}

// One step of the hand: `step` in lockstep, else `command` and the next object state.
modex::InHandObjectState ReorientService::execute(const Eigen::VectorXd& action, double period_s) {
  std::vector<double> v(action.data(), action.data() + action.size());
  for (double& x : v) {
    if (!std::isfinite(x)) throw Error("refusing to send a non-finite action");
    x = std::clamp(x, -1.0, 1.0);
  }
  if (step_client_.exists()) {
    modex::StepHand s;
    s.request.action = v;
    s.request.steps = 1;
    s.request.setting = "sequential";
    if (!step_client_.call(s)) throw Error("the hand's step service failed");
    if (!s.response.success) throw Error("the hand refused the step: " + s.response.message);
    return s.response.object;
  }
  const ros::Time sent = ros::Time::now();
  modex::HandCommand cmd;
  cmd.header.stamp = sent;
  cmd.action = v;
  command_pub_.publish(cmd);
  const double max_age = pnh_.param("inhand_max_state_age", 0.5);
  return latestObject(sent, std::max(max_age, 2 * period_s));
}

bool ReorientService::onReorient(modex::Reorient::Request& req, modex::Reorient::Response& res) {
  res.success = false;
  // the whole request first: nothing moves for a bad one
  try {
    if (!req.goal.empty()) {
      Eigen::Vector4d q;
      std::string why;
      if (req.goal.size() != 4) throw Error("goal has " + std::to_string(req.goal.size()) + " values (w, x, y, z expected)");
      for (int i = 0; i < 4; ++i) q[i] = req.goal[i];
      if (!checkUnitQuaternion(q, &why)) throw Error("goal: " + why);
    }
    checkStepsAndTimeout(req.max_steps, req.timeout, "the episode");
    if (req.variant.size() > 256) throw Error("variant is " + quotedValue(req.variant) + " (too long)");
    if (!req.reset && !req.variant.empty()) throw Error("variant is given without reset (it names a new episode's object)");
  } catch (const std::exception& e) {
    res.message = e.what();
    return true;
  }
  std::unique_lock<std::mutex> busy(*busy_, std::try_to_lock);
  if (!busy.owns_lock()) {
    res.message = "busy: a reach, gesture or reorientation is running (call ~stop first)";
    return true;
  }
  *stop_ = false;
  try {
    plan::InHandMpc& planner = mpc();
    modex::InHandObjectState obj;
    bool have = false;
    if (req.reset) {
      modex::ResetHand r;
      r.request.seed = req.seed;
      r.request.variant = req.variant;
      if (!reset_client_.call(r)) throw Error("the hand's reset service (" + reset_client_.getService() + ") failed");
      if (!r.response.success) throw Error("the hand refused the reset: " + r.response.message);
      obj = r.response.object;
      have = true;
    }
    if (!req.goal.empty()) {
      modex::SetInHandGoal g;
      g.request.quaternion = req.goal;
      if (!goal_client_.call(g)) throw Error("the hand's set_goal service (" + goal_client_.getService() + ") failed");
      if (!g.response.success) throw Error("the hand refused the goal: " + g.response.message);
      obj = g.response.object;
      have = true;
    }
    if (!have) obj = latestObject(ros::Time(0), 2.0);
    const double period = 0.01;  // the in-hand step: 5 frames of 2 ms
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(req.timeout > 0 ? req.timeout : 1e9);
    res.start_cos = obj.cos;
    ++episode_;
    planner.resetEpisode();  // a new episode: no plan and no previous state carried over
    int steps = 0;
    std::string why = "the episode ended";
    while (true) {
      if (obj.solved) { why = "solved"; break; }
      if (obj.dropped) { why = "dropped"; break; }
      if (obj.done) { why = "the episode ended (" + std::to_string(obj.step) + " steps)"; break; }
      if (req.max_steps > 0 && steps >= req.max_steps) { why = "max_steps reached"; break; }
      if (*stop_) { why = "stopped by ~stop"; break; }
      if (ros::WallTime::now() > deadline) { why = "timeout"; break; }
      if (!ros::ok()) { why = "shutting down"; break; }
      const Eigen::VectorXd s = stateOf(obj);
      plan::PlanResult p;
      const Eigen::VectorXd a = planner.act(s, vec(obj.goal_position), vec(obj.goal_axis), &p);
      res.step_ms.push_back(p.compute_ms);
      const modex::InHandObjectState next = execute(a, period);
      modex::Transition t;
      t.header.stamp = next.header.stamp;
      t.hand = "myohand";
      t.setting = "sequential";
      t.episode = episode_;
      t.step = steps;
      t.state.assign(s.data(), s.data() + s.size());
      t.action.assign(a.data(), a.data() + a.size());
      t.next_state.assign(next.state.begin(), next.state.end());
      transitions_pub_.publish(t);
      obj = next;
      ++steps;
    }
    res.success = true;
    res.solved = obj.solved;
    res.dropped = obj.dropped;
    res.steps = steps;
    res.final_cos = obj.cos;
    res.final_position_error_m = obj.position_error;
    res.object = obj;
    res.message = why + " after " + std::to_string(steps) + " steps: cos " + number(res.start_cos) + " -> " +
                  number(obj.cos) + ", position error " + number(100 * obj.position_error) + " cm";
    ROS_INFO("planner_node: reorient %s", res.message.c_str());
  } catch (const std::exception& e) {
    res.message = e.what();
    ROS_WARN("planner_node: reorient failed: %s", e.what());
  }
  return true;
}

}  // namespace modex

#include "rotate_service.h"

#include "inhand_service_common.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "modex/HandCommand.h"
#include "modex/StepHand.h"
#include "modex/Transition.h"
#include "modex/core/error.h"
#include "modex/core/input_checks.h"
#include "modex/core/rotation_data.h"
#include "modex/core/rotation_task.h"
#include "modex/plan/parallel.h"

namespace modex {

namespace {
Eigen::VectorXd jointsOf(const modex::HandState& h) {
  if (h.joint_positions.size() != static_cast<size_t>(kRotationHandDim)) {
    throw Error("the hand's state carries " + std::to_string(h.joint_positions.size()) +
                " joint positions, the XHAND rotation needs 12 (is the hand an XHAND?)");
  }
  return Eigen::Map<const Eigen::VectorXd>(h.joint_positions.data(), kRotationHandDim);
}
double degrees(double rad) { return rad * 180.0 / M_PI; }
}  // namespace

RotateService::RotateService(ros::NodeHandle& pnh, ros::NodeHandle& hand_nh, std::atomic<bool>* stop,
                             std::mutex* busy)
    : pnh_(pnh), hand_nh_(hand_nh), stop_(stop), busy_(busy) {
  const std::string object = pnh_.param<std::string>("rotate_object", "cube");
  const std::string topic = pnh_.param<std::string>("rotate_object_topic", "/tag_tracker/" + object + "/state");
  hand_sub_ = hand_nh_.subscribe("state", 10, &RotateService::onHand, this);
  object_sub_ = pnh_.subscribe(topic, 10, &RotateService::onObject, this);
  command_pub_ = hand_nh_.advertise<modex::HandCommand>("command", 10);
  transitions_pub_ = pnh_.advertise<modex::Transition>("rotate_transitions", 500);
  hand_transitions_pub_ = pnh_.advertise<modex::Transition>("rotate_hand_transitions", 500);
  step_client_ = hand_nh_.serviceClient<modex::StepHand>("step");
  server_ = pnh_.advertiseService("rotate", &RotateService::onRotate, this);
}

void RotateService::onHand(const modex::HandState::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  hand_ = *msg;
  have_hand_ = true;
  if (!command_sent_.isZero() && msg->header.stamp > command_sent_ && state_latency_) {
    state_latency_->push_back(1e3 * (ros::Time::now() - command_sent_).toSec());
    command_sent_ = ros::Time();
  }
}

void RotateService::onObject(const modex::ObjectState::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  object_ = *msg;
  have_object_ = true;
  object_arrival_ = ros::WallTime::now();
}

plan::InHandMpc& RotateService::mpc() {
  const std::string path = pnh_.param<std::string>("rotate_model", "");
  if (path.empty()) {
    throw Error("no rotation model: set ~rotate_model to an XHAND in-hand model file (trainer_node kind inhand)");
  }
  const FileVersion version = FileVersion::of(path);
  if (version != model_version_ || !mpc_) {
    mpc_.reset();
    auto model = loadCheckedInHandModel(path, "~rotate_model");
    if (model->info.hand != "xhand") {
      throw Error("~rotate_model " + quotedValue(path) + " is a " + model->info.hand + " in-hand model (task " +
                  model->info.task + "); the rotation needs one over the XHAND's joints and the tracker's object state");
    }
    // 10 Hz on one core (docs/real_inhand.md): fewer samples than the simulated tasks' 1,000;
    // from mean 0 every step unless ~rotate_warm_start (warm-started, the cube turned further
    // but lost its tag under the fingers in 7 of 10 trials)
    const plan::PlannerConfig cfg = inhandPlannerParams(pnh_, "rotate", 300);
    const int threads = plan::checkedThreads(pnh_.param("rotate_threads", 1), "~rotate_threads");
    // ~rotate_max_action_change (0: off): smooth plans, each step's joint targets at most this
    // far from the last (plan::RateLimitedActions), for a model trained on walk exploration
    const double max_change = pnh_.param("rotate_max_action_change", 0.0);
    auto mpc = std::make_unique<plan::InHandMpc>(model, cfg, plan::InHandCostConfig{}, threads);
    if (max_change != 0) {
      try {
        mpc->limitActionChange(max_change);  // refuses a value outside (0, 2]
      } catch (const Error& e) {
        throw Error(std::string("~rotate_max_action_change (0: off): ") + e.what());
      }
    }
    mpc_ = std::move(mpc);
    ROS_INFO("planner_node: ~rotate_model %s loaded", path.c_str());
    model_version_ = version;
  }
  return *mpc_;
}

RotationCostConfig RotateService::costParams() const {
  // ~rotate_orientation_term: cosine (1 - cos of the yaw error, the default) or angle (|error|);
  // ~rotate_position_weight: the image-position term's weight (rotation_task.h)
  RotationCostConfig cost;
  try {
    cost.orientation_term = orientationTermNamed(pnh_.param<std::string>("rotate_orientation_term", "cosine"));
    cost.position_weight = pnh_.param("rotate_position_weight", cost.position_weight);
    cost.validate();
  } catch (const Error& e) {
    throw Error(std::string("~rotate_orientation_term / ~rotate_position_weight: ") + e.what());
  }
  return cost;
}

RotateService::Seen RotateService::observe(const ros::Time& after, bool lockstep) {
  const double max_age = pnh_.param("rotate_max_pose_age", 0.3);
  const double camera_wait = pnh_.param("rotate_camera_wait", 1.0);
  Seen s;
  const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(camera_wait);
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const bool hand_ok = lockstep ? !last_step_state_.header.stamp.isZero() || have_hand_ : have_hand_;
      if (hand_ok) {
        s.hand = lockstep && !last_step_state_.header.stamp.isZero() ? last_step_state_ : hand_;
        const bool hand_new = after.isZero() || s.hand.header.stamp > after;
        // lockstep: the tracker's state of an image taken at or after the hand's state
        const bool object_new = have_object_ && (!lockstep || object_.header.stamp >= s.hand.header.stamp);
        if (hand_new && object_new) {
          s.object = object_;
          break;
        }
      }
    }
    if (ros::WallTime::now() > give_up || !ros::ok()) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!have_hand_ && last_step_state_.header.stamp.isZero()) {
        throw Error("no hand state on " + hand_sub_.getTopic() + " within " + number(camera_wait) + " s");
      }
      s.hand = lockstep && !last_step_state_.header.stamp.isZero() ? last_step_state_ : hand_;
      s.object = object_;
      s.fresh = false;
      if (!after.isZero() && !(s.hand.header.stamp > after)) {
        s.hand_answered = false;
        s.why = "no new hand state on " + hand_sub_.getTopic() + " within " + number(camera_wait) +
                " s (the hand stopped answering: a fault, an e-stop, a cable?)";
      } else if (!have_object_) {
        s.why = "no object state on " + object_sub_.getTopic() + " (is the tag tracker running?)";
      } else {
        s.why = "no tracker state for the image after the step on " + object_sub_.getTopic() + " within " +
                number(camera_wait) + " s";
      }
      return s;
    }
    ros::WallDuration(0.002).sleep();
  }
  const double age = lockstep ? (s.hand.header.stamp - s.object.header.stamp).toSec()
                              : (ros::Time::now() - s.object.header.stamp).toSec();
  s.why = trackedStateProblem(s.object.visible, age, max_age, s.object.u, s.object.v, s.object.yaw);
  s.fresh = s.why.empty();
  return s;
}

void RotateService::execute(const std::vector<double>& action, bool lockstep) {
  for (double x : action) {
    if (!std::isfinite(x)) throw Error("refusing to send a non-finite action");
  }
  if (lockstep) {
    modex::StepHand s;
    s.request.action = action;  // empty: the hand holds what it holds
    s.request.steps = 1;
    s.request.setting = "sequential";
    if (!step_client_.call(s)) throw Error("the hand's step service failed");
    if (!s.response.success) throw Error("the hand refused the step: " + s.response.message);
    std::lock_guard<std::mutex> lock(mutex_);
    last_step_state_ = s.response.state;
    return;
  }
  if (action.empty()) return;  // holding: no new command
  modex::HandCommand cmd;
  cmd.header.stamp = ros::Time::now();
  cmd.action = action;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    command_sent_ = cmd.header.stamp;
  }
  command_pub_.publish(cmd);
}

bool RotateService::onRotate(modex::Rotate::Request& req, modex::Rotate::Response& res) {
  res.success = false;
  const int max_held = pnh_.param("rotate_max_held", 20);
  const double period = pnh_.param("rotate_period", 0.1);  // the XHAND's 10 Hz
  // ~rotate_stop_deg: the call ends once the tracker reads the yaw within this of the goal.
  // Success stays the paper's 3 degrees; a tighter stop leaves a margin for the tracker's own
  // error (about 1 degree), so that a trial it calls solved is solved in truth too.
  const double stop_deg = pnh_.param("rotate_stop_deg", 3.0);
  // the whole request first: nothing moves for a bad one
  try {
    checkRotationTarget(req.rotation);
    checkStepsAndTimeout(req.max_steps, req.timeout, "~rotate_max_steps");
    if (max_held < 1 || !std::isfinite(period) || period <= 0 || period > 10) {
      throw Error("~rotate_max_held must be >= 1 and ~rotate_period in (0, 10] s");
    }
    if (!(stop_deg > 0 && stop_deg * M_PI / 180 <= kRotationSuccessRad * (1 + 1e-12))) {
      const std::string success = number(degrees(kRotationSuccessRad));
      throw Error("~rotate_stop_deg is " + number(stop_deg) + ": it must be in (0, " + success +
                  "] degrees (the call stops within it; success is within " + success + ")");
    }
  } catch (const std::exception& e) {
    res.message = e.what();
    return true;
  }
  std::unique_lock<std::mutex> busy(*busy_, std::try_to_lock);
  if (!busy.owns_lock()) {
    res.message = "busy: a reach, gesture, reorientation or rotation is running (call ~stop first)";
    return true;
  }
  *stop_ = false;
  try {
    const bool lockstep = step_client_.exists();
    plan::InHandMpc* planner = req.random_actions ? nullptr : &mpc();
    if (planner) {
      planner->reseed(req.seed);
      planner->resetEpisode();
    }
    std::mt19937_64 rng(req.seed);
    // exploration: each episode's targets uniform within a scale drawn in [0.1, 1] about the
    // rest pose (action 0): the full range for the hand model's coverage, gentle episodes
    // that keep the object in the hand for the object model's
    const double scale = std::uniform_real_distribution<double>(0.1, 1.0)(rng);
    const std::string explore_mode = pnh_.param<std::string>("rotate_explore", "uniform");
    if (!isRotationExploreMode(explore_mode)) {
      throw Error("~rotate_explore is " + quotedValue(explore_mode) + " (expected uniform, hold or walk)");
    }
    Eigen::VectorXd explore_action = Eigen::VectorXd::Zero(kRotationHandDim);
    int explore_hold = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_step_state_ = modex::HandState();
    }
    Seen seen = observe(ros::Time(0), lockstep);
    if (!seen.fresh) throw Error("cannot start: " + seen.why + "; nothing moved");
    jointsOf(seen.hand);
    res.start_yaw = seen.object.yaw;
    res.goal_yaw = std::remainder(seen.object.yaw + req.rotation, 2 * M_PI);
    plan::RotationCost cost(res.goal_yaw, seen.object.u, seen.object.v, costParams());
    const int max_steps = req.max_steps > 0 ? req.max_steps : pnh_.param("rotate_max_steps", 100);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(req.timeout > 0 ? req.timeout : 1e9);
    ++episode_;  // the object pairs' episodes: one per call and one more after each gap
    const int call = ++calls_;  // the hand transitions' episode: every executed step of the call
    int held_run = 0, step = 0, pair = 0;
    double last_yaw = seen.object.yaw;
    std::string why = "max_steps reached";
    ros::WallTime tick = ros::WallTime::now(), last_command;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      state_latency_ = &res.state_latency_ms;
      command_sent_ = ros::Time();
    }
    // the latency sink is this call's response: never written after the call returns
    const std::shared_ptr<void> detach(nullptr, [this](void*) {
      std::lock_guard<std::mutex> lock(mutex_);
      state_latency_ = nullptr;
    });
    while (true) {
      if (seen.fresh) last_yaw = seen.object.yaw;
      const double error = angleDifference(last_yaw, res.goal_yaw);
      if (!req.random_actions && seen.fresh && std::abs(error) <= stop_deg * M_PI / 180) { why = "solved"; break; }
      if (res.steps >= max_steps) break;
      if (held_run >= max_held) { why = "held " + std::to_string(held_run) + " steps in a row (" + seen.why + ")"; break; }
      if (*stop_) { why = "stopped by ~stop"; break; }
      if (ros::WallTime::now() > deadline) { why = "timeout"; break; }
      if (!ros::ok()) { why = "shutting down"; break; }
      std::vector<double> action;
      Eigen::VectorXd state;
      if (seen.fresh) state = rotationState(jointsOf(seen.hand), seen.object.u, seen.object.v, seen.object.yaw);
      // Hold (no new command) on a silent hand, in exploration too (a fault, an e-stop, a cable:
      // its stale state would make the next transition a false one), and when planning from a
      // lost or stale pose.
      if (!seen.hand_answered || (planner && !seen.fresh)) {
        ++held_run;
        ++res.held_steps;
        ++step;  // no transition for a held step: the hand's next one is not consecutive with the last
        if (planner) planner->forgetPreviousState();  // a velocity-input model's next change must not span the hold
        ROS_WARN_THROTTLE(1.0, "planner_node: rotate holding: %s", seen.why.c_str());
      } else if (!planner) {  // exploration acts whatever the tracker sees: the hand model needs every step
        held_run = 0;
        explore_action = rotationExplorationAction(explore_mode, explore_action, scale, &explore_hold, rng);
        action.assign(explore_action.data(), explore_action.data() + explore_action.size());
      } else {
        if (!lockstep) {
          std::lock_guard<std::mutex> lock(mutex_);
          res.pose_latency_ms.push_back(1e3 * (object_arrival_.toSec() - seen.object.header.stamp.toSec()));
        }
        plan::PlanResult p;
        const Eigen::VectorXd a = planner->act(state, cost, &p);
        res.step_ms.push_back(p.compute_ms);
        if (!lockstep) {
          const ros::WallTime now = ros::WallTime::now();
          if (!last_command.isZero()) res.cycle_ms.push_back(1e3 * (now - last_command).toSec());
          last_command = now;
        }
        action.assign(a.data(), a.data() + a.size());
        held_run = 0;
      }
      const ros::Time before = seen.hand.header.stamp;
      execute(action, lockstep);
      if (!lockstep) {  // the hand's own clock: the next control period
        tick += ros::WallDuration(period);
        const ros::WallTime now = ros::WallTime::now();
        if (tick > now) (tick - now).sleep(); else tick = now;
      }
      const Seen next = observe(before, lockstep);
      ++res.steps;
      if (!action.empty() && !next.hand_answered) {
        ++step;  // the step's outcome was never seen: no transition, and the next one starts anew
        if (pair > 0) {
          pair = 0;
          ++episode_;
        }
      } else if (!action.empty()) {
        modex::Transition t;
        t.header.stamp = next.hand.header.stamp;
        t.hand = "xhand";
        t.setting = "sequential";
        t.episode = call;
        t.step = step++;
        const Eigen::VectorXd j0 = jointsOf(seen.hand), j1 = jointsOf(next.hand);
        t.state.assign(j0.data(), j0.data() + j0.size());
        t.action.assign(action.begin(), action.end());
        t.next_state.assign(j1.data(), j1.data() + j1.size());
        hand_transitions_pub_.publish(t);
        ++res.hand_transitions;
        if (seen.fresh && next.fresh) {
          const Eigen::VectorXd s1 = rotationState(j1, next.object.u, next.object.v, next.object.yaw);
          t.episode = episode_;
          t.step = pair++;
          t.state.assign(state.data(), state.data() + state.size());
          t.next_state.assign(s1.data(), s1.data() + s1.size());
          transitions_pub_.publish(t);
          ++res.transitions;
        } else if (pair > 0) {
          pair = 0;  // a gap: the next seen pair starts a new run of steps
          ++episode_;
        }
      }
      seen = next;
    }
    if (seen.fresh) last_yaw = seen.object.yaw;
    res.success = true;
    res.final_yaw = last_yaw;
    res.final_error = angleDifference(last_yaw, res.goal_yaw);
    res.solved = std::abs(res.final_error) <= kRotationSuccessRad;
    res.message = why + " after " + std::to_string(res.steps) + " steps (" + std::to_string(res.held_steps) +
                  " held): yaw " + number(degrees(res.start_yaw)) + " -> " + number(degrees(last_yaw)) +
                  " degrees, goal " + number(degrees(res.goal_yaw)) + ", error " + number(degrees(res.final_error));
    ROS_INFO("planner_node: rotate %s", res.message.c_str());
  } catch (const std::exception& e) {
    res.message = e.what();
    ROS_WARN("planner_node: rotate failed: %s", e.what());
  }
  return true;
}

}  // namespace modex

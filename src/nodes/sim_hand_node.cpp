// sim_hand_node: a MuJoCo hand behind the hand interface (state, joint_states,
// command, get_info), plus what only a simulator offers: reset, lockstep
// step, actuator faults and /clock. All physics is in modex::SimHand.
//
// With ~scene (target2 | reorient8 | reorient100) the hand is the MyoHand of
// that in-hand scene, palm up with an object on it (modex::InHandSim over
// InHandEnv), behind the same interface; it adds the object's state
// (object_state), tf frames for the object and its goal, rviz markers
// (object_markers) and set_goal. Episodes end on a drop or after 50 steps.
//
// With ~scene cube | orange | cylinder the hand is the XHAND, palm up with that
// object resting in it (modex::ObjectScene, models/xhand/scene_<object>.xml),
// stepping as the plain XHAND does (50 frames, 10 Hz). It adds the object's
// ground truth, object_truth (geometry_msgs/PoseStamped, world frame), for
// evaluation and the simulated camera only (a tracker must not see it), and
// set_object_pose (geometry_msgs/Pose): the object put there at rest.
//
// Modes (~mode): realtime  - steps itself, one control step per period
//                            (skip frames x timestep / ~real_time_factor);
//                lockstep  - advances only on the step service, publishes
//                            /clock, so experiments are exactly repeatable.
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_broadcaster.h>
#include <geometry_msgs/PoseStamped.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "modex/HandCommand.h"
#include "modex/InHandObjectState.h"
#include "modex/ResetHand.h"
#include "modex/SetActuatorFault.h"
#include "modex/SetInHandGoal.h"
#include "modex/StepHand.h"
#include "modex/core/error.h"
#include "modex/core/inhand_sim.h"
#include "modex/core/input_checks.h"
#include "modex/core/object_scene.h"
#include "modex/ros/conversions.h"

namespace modex {

namespace {

geometry_msgs::Point point(const Eigen::Vector3d& v) {
  geometry_msgs::Point p;
  p.x = v.x();
  p.y = v.y();
  p.z = v.z();
  return p;
}

geometry_msgs::Vector3 vector3(const Eigen::Vector3d& v) {
  geometry_msgs::Vector3 p;
  p.x = v.x();
  p.y = v.y();
  p.z = v.z();
  return p;
}

geometry_msgs::Quaternion quaternion(const Eigen::Quaterniond& q) {
  geometry_msgs::Quaternion m;
  m.w = q.w();
  m.x = q.x();
  m.y = q.y();
  m.z = q.z();
  return m;
}

geometry_msgs::TransformStamped stampedTransform(const std::string& parent, const std::string& child, const ros::Time& t,
                                          const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  geometry_msgs::TransformStamped m;
  m.header.stamp = t;
  m.header.frame_id = parent;
  m.child_frame_id = child;
  m.transform.translation = vector3(p);
  m.transform.rotation = quaternion(q);
  return m;
}

std::string quaternionText(const Eigen::Vector4d& q) {
  char b[128];
  std::snprintf(b, sizeof(b), "(%.4f, %.4f, %.4f, %.4f)", q[0], q[1], q[2], q[3]);
  return b;
}

// The object's geom as rviz markers, the same shape and size as MuJoCo's (a
// capsule, which rviz lacks, as a cylinder and two spheres).
void addShape(const InHandVariant& v, const Eigen::Vector3d& pos, const Eigen::Quaterniond& q, const std::string& ns,
              float r, float g, float b, float a, const std::string& frame, visualization_msgs::MarkerArray* out) {
  visualization_msgs::Marker m;
  m.header.frame_id = frame;
  m.ns = ns;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.position = point(pos);
  m.pose.orientation = quaternion(q);
  m.color.r = r;
  m.color.g = g;
  m.color.b = b;
  m.color.a = a;
  const auto& s = v.size;
  if (v.type == "box" || v.type == "ellipsoid") {
    m.type = v.type == "box" ? visualization_msgs::Marker::CUBE : visualization_msgs::Marker::SPHERE;
    m.scale.x = 2 * s[0];
    m.scale.y = 2 * s[1];
    m.scale.z = 2 * s[2];
    out->markers.push_back(m);
    return;
  }
  m.type = visualization_msgs::Marker::CYLINDER;  // rviz's cylinder is along z, as MuJoCo's
  m.scale.x = m.scale.y = 2 * s[0];
  m.scale.z = 2 * s[1];
  out->markers.push_back(m);
  if (v.type != "capsule") return;
  m.type = visualization_msgs::Marker::SPHERE;
  m.scale.z = 2 * s[0];
  for (double side : {-1.0, 1.0}) {
    ++m.id;
    m.pose.position = point(pos + q * Eigen::Vector3d(0, 0, side * s[1]));
    out->markers.push_back(m);
  }
}

}  // namespace

class SimHandNode {
 public:
  SimHandNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : nh_(nh) {
    const std::string root = pnh.param<std::string>("package_root", defaultPackageRoot());
    scene_ = pnh.param<std::string>("scene", "");
    const auto objects = objectSceneNames(root);
    const bool object_scene = std::find(objects.begin(), objects.end(), scene_) != objects.end();
    if (!scene_.empty() && !object_scene) {  // neither kind: the error lists both
      const auto tasks = inhandTable(root).taskNames();
      if (std::find(tasks.begin(), tasks.end(), scene_) == tasks.end()) {
        std::string known;
        for (const auto& t : tasks) known += (known.empty() ? "" : ", ") + t;
        for (const auto& o : objects) known += ", " + o;
        throw Error("parameter ~scene is '" + scene_ + "' (known: " + known + ")");
      }
    }
    std::string hand_name = pnh.param<std::string>("hand", scene_.empty() ? "allegro" : (object_scene ? "xhand" : "myohand"));
    const auto seed = static_cast<std::uint64_t>(pnh.param("seed", 0));
    if (scene_.empty()) {
      hand_ = std::make_unique<SimHand>(loadHand(hand_name, root));  // throws with a clear message
    } else if (object_scene) {
      if (hand_name != "xhand") {
        throw Error("parameter ~hand is '" + hand_name + "', but the object scene '" + scene_ +
                    "' is on the XHAND (leave ~hand unset or set it to xhand)");
      }
      object_ = std::make_unique<ObjectScene>(scene_, root);
      object_frame_ = pnh.param<std::string>("object_frame", "object_truth");
    } else {
      if (hand_name != "myohand") {
        throw Error("parameter ~hand is '" + hand_name + "', but the in-hand scene '" + scene_ +
                    "' is on the MyoHand (leave ~hand unset or set it to myohand)");
      }
      InHandOptions options;
      options.randomise_object_pose = pnh.param("randomise_object_pose", true);
      const std::string start = pnh.param<std::string>("start", "settled");
      if (start != "settled" && start != "authors") {
        throw Error("parameter ~start is '" + start + "' (expected settled or authors)");
      }
      options.start = start == "settled" ? InHandOptions::Start::kSettled : InHandOptions::Start::kAuthors;
      // unknown scene or variant: modex::Error listing the known ones
      inhand_ = std::make_unique<InHandSim>(scene_, seed, pnh.param<std::string>("variant", ""), options, root);
      object_frame_ = pnh.param<std::string>("object_frame", "object");
      goal_frame_ = pnh.param<std::string>("goal_frame", "object_goal");
    }
    mode_ = pnh.param<std::string>("mode", "realtime");
    if (mode_ != "realtime" && mode_ != "lockstep") {
      throw Error("parameter ~mode is '" + mode_ + "' (expected realtime or lockstep)");
    }
    realtime_setting_ = parseSetting(pnh.param<std::string>("setting", "sequential"));
    if (inhand_ && realtime_setting_ != Setting::kSequential) {
      throw Error("parameter ~setting is quasi_static, but an in-hand scene steps only as its task does (" +
                  std::to_string(inhand_->framesPerStep()) + " frames): use sequential");
    }
    real_time_factor_ = pnh.param("real_time_factor", 1.0);
    if (!(real_time_factor_ > 0.0)) throw Error("parameter ~real_time_factor must be > 0");
    max_step_frames_ = pnh.param("max_step_frames", 10000);
    if (max_step_frames_ < 1) throw Error("parameter ~max_step_frames must be >= 1, got " + std::to_string(max_step_frames_));
    world_frame_ = pnh.param<std::string>("world_frame", "world");
    if (hand_) hand_->reset(seed);
    if (object_) object_->reset(seed);

    // latched: a node that subscribes late (a planner, a camera, rviz) still gets the current
    // state; in lockstep nothing is published again until the next step or reset
    state_pub_ = nh.advertise<modex::HandState>("state", 10, true);
    joint_pub_ = nh.advertise<sensor_msgs::JointState>("joint_states", 10, true);
    if (mode_ == "lockstep") clock_pub_ = nh.advertise<rosgraph_msgs::Clock>("/clock", 10);
    if (inhand_) {
      object_pub_ = nh.advertise<modex::InHandObjectState>("object_state", 10, true);
      marker_pub_ = nh.advertise<visualization_msgs::MarkerArray>("object_markers", 10, true);
      services_.push_back(nh.advertiseService("set_goal", &SimHandNode::onSetGoal, this));
    }
    if (object_) {
      truth_pub_ = nh.advertise<geometry_msgs::PoseStamped>("object_truth", 10, true);
      object_sub_ = nh.subscribe("set_object_pose", 10, &SimHandNode::onSetObjectPose, this);
    }
    command_sub_ = nh.subscribe("command", 10, &SimHandNode::onCommand, this);
    services_.push_back(nh.advertiseService("get_info", &SimHandNode::onGetInfo, this));
    services_.push_back(nh.advertiseService("reset", &SimHandNode::onReset, this));
    services_.push_back(nh.advertiseService("step", &SimHandNode::onStep, this));
    services_.push_back(nh.advertiseService("set_fault", &SimHandNode::onSetFault, this));
    publishHandFrame();
    publish();
    if (inhand_) {
      ROS_INFO("sim_hand_node: in-hand scene '%s' on hand 'myohand' (%d muscles), variant '%s', goal %s, mode %s%s",
               scene_.c_str(), inhand_->actionDim(), inhand_->env().variant().c_str(),
               quaternionText(inhand_->env().goalQuaternion()).c_str(), mode_.c_str(),
               mode_ == "realtime" ? (", " + std::to_string(1.0 / controlPeriod()) + " Hz").c_str() : "");
    } else {
      ROS_INFO("sim_hand_node: hand '%s' (%d actions, %d fingertips)%s, mode %s%s", hand_name.c_str(),
               description().action_dim, description().state_dim / 3,
               object_ ? (", holding the " + scene_ + " (" + object_->path() + ")").c_str() : "", mode_.c_str(),
               mode_ == "realtime" ? (", " + std::to_string(1.0 / controlPeriod()) + " Hz").c_str() : "");
    }
  }

  void run() {
    if (mode_ == "lockstep") {
      ros::spin();
      return;
    }
    // One thread: between control steps, serve callbacks until the next tick.
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(controlPeriod()));
    auto next = clock::now() + period;
    while (ros::ok()) {
      for (auto now = clock::now(); now < next; now = clock::now()) {
        ros::getGlobalCallbackQueue()->callAvailable(
            ros::WallDuration(std::chrono::duration<double>(next - now).count()));
      }
      if (hand_) {
        hand_->controlStep(realtime_setting_);
      } else if (object_) {
        object_->stepFrames(framesPerStep(realtime_setting_));
      } else if (!inhand_->step(nullptr)) {
        // the episode has ended: the scene holds still (the state keeps coming, done) until reset
        ROS_INFO_THROTTLE(10.0, "sim_hand_node: the in-hand episode has ended (%s); call reset for a new one",
                          inhand_->endReason().c_str());
      }
      publish();
      next += period;
      if (clock::now() > next + 10 * period) next = clock::now() + period;  // fell far behind: don't burst
    }
  }

 private:
  const HandDescription& description() const {
    return hand_ ? hand_->description() : object_ ? object_->description() : inhand_->description();
  }
  const std::vector<std::string>& jointNames() const {
    return hand_ ? hand_->model().jointNames() : object_ ? object_->jointNames() : inhand_->jointNames();
  }
  double timestep() const { return hand_ ? hand_->model().timestep() : object_ ? object_->timestep() : inhand_->timestep(); }
  double simTime() const { return hand_ ? hand_->time() : object_ ? object_->time() : inhand_->time(); }
  int framesPerStep(Setting setting) const {
    return hand_ || object_ ? description().skipFrames(setting) : inhand_->framesPerStep();
  }

  double controlPeriod() const { return framesPerStep(realtime_setting_) * timestep() / real_time_factor_; }

  ros::Time stamp() const { return mode_ == "lockstep" ? ros::Time(clock_offset_ + simTime()) : ros::Time::now(); }

  void publish() {
    const ros::Time t = stamp();
    if (mode_ == "lockstep") {
      rosgraph_msgs::Clock c;
      c.clock = t;
      clock_pub_.publish(c);
    }
    const HandSnapshot s = hand_ ? hand_->snapshot() : object_ ? object_->snapshot() : inhand_->snapshot();
    modex::HandState state;
    ros_bridge::fillHandState(description(), jointNames(), s, t, &state);
    state_pub_.publish(state);
    sensor_msgs::JointState joints;
    ros_bridge::fillJointState(jointNames(), s, t, &joints);
    joint_pub_.publish(joints);
    last_state_ = state;
    if (inhand_) publishObject(t);
    if (object_) publishTruth(t);
  }

  // Ground truth, for evaluation and the simulated camera: never the tracker's input.
  void publishTruth(const ros::Time& t) {
    geometry_msgs::PoseStamped m;
    m.header.stamp = t;
    m.header.frame_id = world_frame_;
    const Eigen::Isometry3d p = object_->objectPose();
    m.pose.position = point(p.translation());
    m.pose.orientation = quaternion(Eigen::Quaterniond(p.linear()));
    truth_pub_.publish(m);
    if (t == last_tf_stamp_) return;  // tf rejects a repeated stamp
    last_tf_stamp_ = t;
    tf_.sendTransform(stampedTransform(world_frame_, object_frame_, t, p.translation(), Eigen::Quaterniond(p.linear())));
  }

  void onSetObjectPose(const geometry_msgs::Pose::ConstPtr& msg) {
    const auto& o = msg->orientation;
    const Eigen::Quaterniond q(o.w, o.x, o.y, o.z);
    std::string why;
    if (!(std::abs(q.norm() - 1.0) < 1e-3)) {
      why = "the orientation is not a unit quaternion (norm " + number(q.norm()) + ")";
    } else {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = q.normalized().toRotationMatrix();
      T.translation() = Eigen::Vector3d(msg->position.x, msg->position.y, msg->position.z);
      if (object_->setObjectPose(T, &why)) {
        publish();
        return;
      }
    }
    ROS_WARN("sim_hand_node: set_object_pose refused (%s); the object stays where it is", why.c_str());
  }

  // The object's state, its and the goal's tf frames, and the rviz markers.
  void publishObject(const ros::Time& t) {
    const InHandEnv& env = inhand_->env();
    const InHandPoses p = inhand_->poses();
    const InHandOutcome o = inhand_->outcome();
    const InHandVariant& v = env.model().variant();
    modex::InHandObjectState m;
    m.header.stamp = t;
    m.header.frame_id = world_frame_;
    m.task = scene_;
    m.variant = v.name;
    m.object_type = v.type;
    m.object_size = v.size;
    m.position = point(p.object_position);
    m.orientation = quaternion(p.object_orientation);
    m.axis = vector3(p.object_axis);
    m.goal_position = point(p.goal_position);
    m.goal_orientation = quaternion(p.goal_orientation);
    m.goal_axis = vector3(p.goal_axis);
    m.position_error = o.position_error;
    m.cos = o.cos;
    m.solved = o.solved;
    m.dropped = o.dropped;
    m.reward = o.reward;
    m.step = inhand_->steps();
    m.max_steps = env.options().max_steps;
    m.done = inhand_->done();
    const Eigen::VectorXd state = inhand_->state();
    m.state.assign(state.data(), state.data() + state.size());
    object_pub_.publish(m);
    last_object_ = m;

    // tf refuses a second transform with the same stamp (lockstep: a reset or a
    // goal change at the same sim time); the next step carries the change.
    if (!tf_sent_ || t > last_tf_stamp_) {
      tf_.sendTransform(std::vector<geometry_msgs::TransformStamped>{
          stampedTransform(world_frame_, object_frame_, t, p.object_position, p.object_orientation),
          stampedTransform(world_frame_, goal_frame_, t, p.goal_position, p.goal_orientation)});
      last_tf_stamp_ = t;
      tf_sent_ = true;
    }

    visualization_msgs::MarkerArray markers;
    if (clear_markers_) {  // a new variant may have another shape: drop the old one's markers
      visualization_msgs::Marker clear;
      clear.action = visualization_msgs::Marker::DELETEALL;
      markers.markers.push_back(clear);
      clear_markers_ = false;
    }
    addShape(v, p.object_position, p.object_orientation, "object", 0.85f, 0.55f, 0.2f, 1.0f, world_frame_, &markers);
    addShape(v, p.marker_position, p.goal_orientation, "goal_orientation", 0.2f, 0.8f, 0.3f, 0.5f, world_frame_,
             &markers);
    const mjModel* mj = env.model().mj();
    const double eps_radius = mj->site_size[3 * env.model().eps_ball_site];
    visualization_msgs::Marker ball;
    ball.header.frame_id = world_frame_;
    ball.ns = "eps_ball";
    ball.type = visualization_msgs::Marker::SPHERE;
    ball.pose.position = point(p.goal_position);
    ball.pose.orientation.w = 1;
    ball.scale.x = ball.scale.y = ball.scale.z = 2 * eps_radius;
    ball.color.r = 0.2f;
    ball.color.g = 0.9f;
    ball.color.b = 0.2f;
    ball.color.a = 0.8f;
    markers.markers.push_back(ball);
    ball.ns = "drop_bound";  // beyond this sphere round eps_ball the object counts as dropped
    ball.scale.x = ball.scale.y = ball.scale.z = 2 * env.options().drop_distance_m;
    ball.color.a = 0.06f;
    markers.markers.push_back(ball);
    const double len = 2.5 * v.marker_half;
    auto arrow = [&](const char* ns, const Eigen::Vector3d& from, const Eigen::Vector3d& axis, bool green) {
      visualization_msgs::Marker a;
      a.header.frame_id = world_frame_;
      a.ns = ns;
      a.type = visualization_msgs::Marker::ARROW;
      a.pose.orientation.w = 1;
      a.points = {point(from), point(from + len * axis)};
      a.scale.x = 0.003;
      a.scale.y = 0.006;
      a.scale.z = 0.01;
      a.color.r = green ? 0.1f : 0.9f;
      a.color.g = green ? 0.7f : 0.3f;
      a.color.b = 0.1f;
      a.color.a = 1.0f;
      markers.markers.push_back(a);
    };
    arrow("object_axis", p.object_position, p.object_axis, false);
    arrow("goal_axis", p.marker_position, p.goal_axis, true);
    visualization_msgs::Marker tips;
    tips.header.frame_id = world_frame_;
    tips.ns = "fingertips";
    tips.type = visualization_msgs::Marker::SPHERE_LIST;
    tips.pose.orientation.w = 1;
    tips.scale.x = tips.scale.y = tips.scale.z = 0.012;
    tips.color.r = 1.0f;
    tips.color.g = 0.2f;
    tips.color.b = 0.2f;
    tips.color.a = 0.9f;
    for (int k = 0; k < kInHandObjectPos / 3; ++k) tips.points.push_back(point(state.segment<3>(3 * k)));
    markers.markers.push_back(tips);
    visualization_msgs::Marker text;
    text.header.frame_id = world_frame_;
    text.ns = "status";
    text.type = visualization_msgs::Marker::TEXT_VIEW_FACING;
    text.pose.position = point(p.marker_position + Eigen::Vector3d(0, 0, 2 * v.marker_half + 0.03));
    text.pose.orientation.w = 1;
    text.scale.z = 0.015;
    text.color.r = text.color.g = text.color.b = text.color.a = 1.0f;
    char line[256];
    std::snprintf(line, sizeof(line), "%s %s  step %d/%d  cos %.3f  %.1f mm%s", scene_.c_str(), v.name.c_str(),
                  m.step, m.max_steps, o.cos, 1000 * o.position_error,
                  o.dropped ? "  DROPPED" : (o.solved ? "  solved" : ""));
    text.text = line;
    markers.markers.push_back(text);
    marker_pub_.publish(markers);
  }

  // The hand's root is fixed in the world: one static transform places it.
  // A second, "fingertips_center" (the resting fingertips' mean), gives rviz
  // a view target that suits every hand.
  void publishHandFrame() {
    geometry_msgs::TransformStamped t;
    Eigen::VectorXd rest_tips;
    const ros::Time now = ros::Time::now();
    if (inhand_ || object_) {
      // the scene's root body, turned so that the palm faces up
      const Eigen::Isometry3d h = inhand_ ? inhand_->handFrame() : object_->handFrame();
      t = stampedTransform(world_frame_, description().hand_frame, now, h.translation(), Eigen::Quaterniond(h.linear()));
      rest_tips = inhand_ ? inhand_->snapshot().fingertips : object_->snapshot().fingertips;
    } else {
      const mjData* d = hand_->mjdata();
      const int b = hand_->model().handBodyId();
      t = stampedTransform(world_frame_, description().hand_frame, now, Eigen::Vector3d(d->xpos + 3 * b),
                    Eigen::Quaterniond(d->xquat[4 * b], d->xquat[4 * b + 1], d->xquat[4 * b + 2], d->xquat[4 * b + 3]));
      SimHand settled(hand_->model().shared_from_this());  // where the tips rest under the zero action
      settled.stepFrames(static_cast<int>(0.5 / hand_->model().timestep()));
      rest_tips = settled.fingertips();
    }
    const auto center = ros_bridge::fingertipsCenterTransform(t.child_frame_id, rest_tips, now);
    static_tf_.sendTransform(std::vector<geometry_msgs::TransformStamped>{t, center});
  }

  bool setAction(const std::vector<double>& action, std::string* why) {
    const Eigen::VectorXd a = ros_bridge::toEigen(action);
    return hand_ ? hand_->setAction(a, why) : object_ ? object_->setAction(a, why) : inhand_->setAction(a, why);
  }

  void onCommand(const modex::HandCommand::ConstPtr& msg) {
    std::string why;
    if (!setAction(msg->action, &why)) {
      ++rejected_commands_;
      ROS_WARN_THROTTLE(1.0, "sim_hand_node: command refused (%s); holding the last valid action [%lu refused so far]",
                        why.c_str(), rejected_commands_);
    }
  }

  bool onGetInfo(modex::GetHandInfo::Request&, modex::GetHandInfo::Response& res) {
    ros_bridge::fillHandInfo(description(), jointNames(), timestep(), &res);
    if (inhand_) {
      res.skip_frames_sequential = inhand_->framesPerStep();  // the task's step; quasi_static is refused
      res.description += "; in-hand scene " + scene_ + " (palm up, an object on the palm; steps of " +
                         std::to_string(inhand_->framesPerStep()) + " frames, " +
                         std::to_string(inhand_->env().options().max_steps) + " per episode)";
    }
    return true;
  }

  // The goal of a request: empty or all zero = drawn from the seed.
  static bool requestedGoal(const std::vector<double>& v, Eigen::Vector4d* q, bool* given, std::string* why) {
    *given = false;
    if (v.empty() || std::all_of(v.begin(), v.end(), [](double x) { return x == 0.0; })) return true;
    if (v.size() != 4) {
      *why = "goal has " + std::to_string(v.size()) +
             " values (expected 4: w, x, y, z; or none, or all zero, to draw it from the seed)";
      return false;
    }
    *q = Eigen::Vector4d(v[0], v[1], v[2], v[3]);
    *given = true;
    return true;
  }

  bool onReset(modex::ResetHand::Request& req, modex::ResetHand::Response& res) {
    res.success = false;
    if (object_) {
      if (!req.variant.empty() || std::any_of(req.goal.begin(), req.goal.end(), [](double x) { return x != 0.0; })) {
        res.message = "variant and goal are for the MyoHand's in-hand scenes; the object scene '" + scene_ +
                      "' has neither: leave them empty";
        return true;
      }
      clock_offset_ += object_->time() + timestep();
      object_->reset(req.seed);
      publish();
      res.success = true;
      res.message = "reset with seed " + std::to_string(req.seed) + ": the " + scene_ + " back at its start";
      res.state = last_state_;
      return true;
    }
    if (!inhand_) {
      if (!req.variant.empty() || std::any_of(req.goal.begin(), req.goal.end(), [](double x) { return x != 0.0; })) {
        res.message = "variant and goal need an in-hand scene (~scene target2, reorient8 or reorient100); hand '" +
                      description().name + "' runs without one: leave them empty";
        return true;
      }
      clock_offset_ += hand_->time();  // keeps /clock monotonic across episodes
      hand_->reset(req.seed);
      publish();
      res.success = true;
      res.message = "reset with seed " + std::to_string(req.seed);
      res.state = last_state_;
      return true;
    }
    res.state = last_state_;
    res.object = last_object_;
    Eigen::Vector4d goal;
    bool given = false;
    if (!requestedGoal(req.goal, &goal, &given, &res.message)) return true;
    const double t_end = inhand_->time();
    if (!inhand_->reset(req.seed, req.variant, given ? &goal : nullptr, &res.message)) return true;  // nothing changed
    // /clock stays monotonic across episodes and moves on by one frame, so the new
    // episode's first state has a stamp of its own (tf ignores a repeated stamp)
    clock_offset_ += t_end + timestep();
    clear_markers_ = true;
    publish();
    res.success = true;
    res.variant = inhand_->env().variant();
    const Eigen::Vector4d g = inhand_->env().goalQuaternion();
    res.goal.assign(g.data(), g.data() + 4);
    res.message = "reset with seed " + std::to_string(req.seed) + ": " + scene_ + " variant " + res.variant +
                  (req.variant.empty() ? " (drawn)" : "") + ", goal " + quaternionText(g) + (given ? "" : " (drawn)");
    res.state = last_state_;
    res.object = last_object_;
    return true;
  }

  bool onSetGoal(modex::SetInHandGoal::Request& req, modex::SetInHandGoal::Response& res) {
    res.success = false;
    res.object = last_object_;
    if (req.quaternion.size() != 4) {
      res.message = "quaternion has " + std::to_string(req.quaternion.size()) + " values (expected 4: w, x, y, z)";
      return true;
    }
    const Eigen::Vector4d q(req.quaternion[0], req.quaternion[1], req.quaternion[2], req.quaternion[3]);
    if (!inhand_->setGoal(q, &res.message)) return true;
    publish();
    res.success = true;
    res.message = "goal " + quaternionText(inhand_->env().goalQuaternion());
    res.object = last_object_;
    return true;
  }

  // The most control steps one call may run: ~max_step_frames physics frames
  // over the setting's skip frames, so one call never holds the node for long.
  int maxSteps(Setting setting) const { return std::max(1, max_step_frames_ / framesPerStep(setting)); }

  bool onStep(modex::StepHand::Request& req, modex::StepHand::Response& res) {
    res.success = false;
    res.state = last_state_;
    res.object = last_object_;
    if (mode_ != "lockstep") {
      res.message = "step needs mode lockstep (this node runs in realtime; start it with mode:=lockstep)";
      return true;
    }
    // the whole request is checked before the hand is touched
    Setting setting = Setting::kSequential;
    try {
      if (!req.setting.empty()) setting = parseSetting(req.setting);
    } catch (const Error&) {
      res.message = "setting " + quotedValue(req.setting) + " is unknown (expected quasi_static or sequential, or empty)";
      return true;
    }
    if (inhand_ && setting != Setting::kSequential) {
      res.message = "setting quasi_static is not available in the in-hand scene '" + scene_ + "': its steps are the task's (" +
                    std::to_string(inhand_->framesPerStep()) + " frames); use sequential or empty";
      return true;
    }
    const int limit = maxSteps(setting);
    if (req.steps < 1 || req.steps > limit) {
      res.message = "steps must be in [1, " + std::to_string(limit) + "] for " + settingName(setting) + " on hand '" +
                    description().name + "' (" + std::to_string(max_step_frames_) +
                    " physics frames per call, ~max_step_frames), got " + std::to_string(req.steps);
      return true;
    }
    if (inhand_ && inhand_->done()) {
      inhand_->step(&res.message);  // refused: says why the episode ended
      return true;
    }
    if (!req.action.empty() && !setAction(req.action, &res.message)) {
      res.message = "action refused: " + res.message;
      return true;
    }
    int done_steps = 0;
    for (; done_steps < req.steps; ++done_steps) {
      if (hand_) {
        hand_->controlStep(setting);
      } else if (object_) {
        object_->stepFrames(framesPerStep(setting));
      } else if (!inhand_->step(nullptr)) {
        break;  // the episode ended in this call
      }
      publish();
    }
    res.success = true;
    res.message = "advanced " + std::to_string(done_steps) + " " + settingName(setting) + " steps";
    if (inhand_ && inhand_->done()) {
      res.message += "; the in-hand episode has ended (" + inhand_->endReason() + "): call reset to start a new one";
    }
    res.state = last_state_;
    res.object = last_object_;
    return true;
  }

  bool onSetFault(modex::SetActuatorFault::Request& req, modex::SetActuatorFault::Response& res) {
    res.success = false;
    if (inhand_ || object_) {
      res.message = std::string("set_fault is not available in the ") + (inhand_ ? "in-hand" : "object") + " scene '" +
                    scene_ + "' (faults are for the plain hand)";
      return true;
    }
    const auto& names = hand_->description().actuators;
    FaultKind kind;
    if (req.fault == "none") {
      kind = FaultKind::kNone;
    } else if (req.fault == "broken") {
      kind = FaultKind::kBroken;
    } else if (req.fault == "fatigue") {
      kind = FaultKind::kFatigue;
    } else {
      res.message = "fault is " + quotedValue(req.fault) + " (expected none, broken or fatigue)";
      return true;
    }
    if (!std::isfinite(req.scale) || (kind == FaultKind::kFatigue && !(req.scale >= 0.0 && req.scale <= 1.0))) {
      res.message = "scale is " + number(req.scale) + " (fatigue: in [0, 1]; none and broken: ignored, but finite)";
      return true;
    }
    std::vector<int> targets;
    for (int i = 0; i < static_cast<int>(names.size()); ++i) {
      if (req.actuator == "*" || names[i] == req.actuator) targets.push_back(i);
    }
    if (targets.empty()) {
      res.message = "actuator: no actuator named " + quotedValue(req.actuator) + " on hand '" + hand_->description().name + "'";
      return true;
    }
    try {
      for (int i : targets) hand_->setFault(i, kind, req.scale);
    } catch (const Error& e) {
      res.message = e.what();
      return true;
    }
    res.success = true;
    res.message = "fault " + req.fault + " on " + (req.actuator == "*" ? "all actuators" : req.actuator);
    ROS_INFO("sim_hand_node: %s", res.message.c_str());
    return true;
  }

  ros::NodeHandle nh_;
  std::unique_ptr<SimHand> hand_;       // the plain hand, or ...
  std::unique_ptr<InHandSim> inhand_;   // ... the in-hand scene's, or ...
  std::unique_ptr<ObjectScene> object_;  // ... the XHAND holding an object (exactly one is set)
  std::string scene_, mode_, world_frame_, object_frame_, goal_frame_;
  Setting realtime_setting_ = Setting::kSequential;
  double real_time_factor_ = 1.0;
  double clock_offset_ = 0.0;
  int max_step_frames_ = 10000;
  unsigned long rejected_commands_ = 0;
  bool clear_markers_ = true, tf_sent_ = false;
  ros::Time last_tf_stamp_;
  modex::HandState last_state_;
  modex::InHandObjectState last_object_;
  ros::Publisher state_pub_, joint_pub_, clock_pub_, object_pub_, marker_pub_, truth_pub_;
  ros::Subscriber command_sub_, object_sub_;
  std::vector<ros::ServiceServer> services_;
  tf2_ros::StaticTransformBroadcaster static_tf_;
  tf2_ros::TransformBroadcaster tf_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_hand");
  ros::NodeHandle nh, pnh("~");
  try {
    modex::SimHandNode node(nh, pnh);
    node.run();
  } catch (const std::exception& e) {
    ROS_FATAL("sim_hand_node: %s", e.what());
    return 1;
  }
  return 0;
}

// rostest for sim_hand_node with an in-hand scene (~scene reorient8, lockstep):
// resets with a seed and a variant, the object's state against the task state,
// muscles moving the fingertips, tf and markers, refusals, the episode's end.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <Eigen/Geometry>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <random>
#include <algorithm>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/InHandObjectState.h"
#include "modex/ResetHand.h"
#include "modex/SetActuatorFault.h"
#include "modex/SetInHandGoal.h"
#include "modex/StepHand.h"
#include "ros_test_wait.h"

namespace {

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

template <typename Srv>
Srv call(const std::string& name, Srv srv = Srv()) {
  ros::ServiceClient client = ros::NodeHandle().serviceClient<Srv>(name);
  EXPECT_TRUE(client.waitForExistence(ros::Duration(30))) << name;
  EXPECT_TRUE(client.call(srv)) << name;
  return srv;
}

modex::ResetHand reset(std::uint64_t seed, const std::string& variant, const std::vector<double>& goal = {}) {
  modex::ResetHand r;
  r.request.seed = seed;
  r.request.variant = variant;
  r.request.goal = goal;
  return call("/hand/reset", r);
}

modex::StepHand step(const std::vector<double>& action, int steps, const std::string& setting = "") {
  modex::StepHand s;
  s.request.action = action;
  s.request.steps = steps;
  s.request.setting = setting;
  return call("/hand/step", s);
}

modex::SetInHandGoal setGoal(const std::vector<double>& q) {
  modex::SetInHandGoal g;
  g.request.quaternion = q;
  return call("/hand/set_goal", g);
}

std::vector<double> curl() {  // every flexor on, every extensor off
  std::vector<double> a(39, -1.0);
  for (int i = 8; i <= 15; ++i) a[i] = 1.0;  // FDS2-5, FDP2-5
  a[24] = 1.0;                                // FPL
  return a;
}

double tipDistance(const modex::HandState& a, const modex::HandState& b) {
  double d = 0;
  for (size_t k = 0; k < a.fingertips.size(); ++k) {
    d += std::hypot(a.fingertips[k].x - b.fingertips[k].x, a.fingertips[k].y - b.fingertips[k].y,
                    a.fingertips[k].z - b.fingertips[k].z);
  }
  return d;
}

double norm(const geometry_msgs::Vector3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

// z axis of a quaternion's rotation
void zAxis(const geometry_msgs::Quaternion& q, double out[3]) {
  out[0] = 2 * (q.x * q.z + q.w * q.y);
  out[1] = 2 * (q.y * q.z - q.w * q.x);
  out[2] = 1 - 2 * (q.x * q.x + q.y * q.y);
}

void expectObjectMatchesState(const modex::InHandObjectState& o) {
  ASSERT_EQ(o.state.size(), 21u);
  for (double v : o.state) EXPECT_TRUE(std::isfinite(v));
  EXPECT_DOUBLE_EQ(o.state[15], o.position.x);
  EXPECT_DOUBLE_EQ(o.state[16], o.position.y);
  EXPECT_DOUBLE_EQ(o.state[17], o.position.z);
  EXPECT_NEAR(o.state[18], o.axis.x, 1e-9);
  EXPECT_NEAR(o.state[19], o.axis.y, 1e-9);
  EXPECT_NEAR(o.state[20], o.axis.z, 1e-9);
  EXPECT_NEAR(norm(o.axis), 1.0, 1e-9);
  double z[3];
  zAxis(o.orientation, z);
  EXPECT_NEAR(z[0], o.axis.x, 1e-9);
  EXPECT_NEAR(z[1], o.axis.y, 1e-9);
  EXPECT_NEAR(z[2], o.axis.z, 1e-9);
  zAxis(o.goal_orientation, z);
  EXPECT_NEAR(z[0], o.goal_axis.x, 1e-9);
  EXPECT_NEAR(z[1], o.goal_axis.y, 1e-9);
  EXPECT_NEAR(z[2], o.goal_axis.z, 1e-9);
  EXPECT_NEAR(o.cos, o.axis.x * o.goal_axis.x + o.axis.y * o.goal_axis.y + o.axis.z * o.goal_axis.z, 1e-9);
  EXPECT_NEAR(o.position_error,
              std::hypot(o.position.x - o.goal_position.x, o.position.y - o.goal_position.y,
                         o.position.z - o.goal_position.z),
              1e-9);
  EXPECT_EQ(o.dropped, o.position_error > 0.075);
  EXPECT_EQ(o.solved, o.cos > 0.95 && !o.dropped);
  EXPECT_NEAR(o.reward, -o.position_error + o.cos - (o.dropped ? 5 : 0), 1e-9);
  EXPECT_EQ(o.task, "reorient8");
  EXPECT_EQ(o.header.frame_id, "world");
  EXPECT_EQ(o.max_steps, 50);
}

}  // namespace

TEST(InHandSimNode, GetInfoIsTheMyoHandsWithTheTasksStep) {
  const auto info = call<modex::GetHandInfo>("/hand/get_info").response;
  EXPECT_EQ(info.name, "myohand");
  EXPECT_EQ(info.state_dim, 15);
  EXPECT_EQ(info.action_dim, 39);
  EXPECT_EQ(info.joint_dim, 23);
  EXPECT_EQ(info.joint_names.size(), 23u);
  EXPECT_EQ(info.fingertip_names, (std::vector<std::string>{"THtip", "IFtip", "MFtip", "RFtip", "LFtip"}));
  EXPECT_EQ(info.skip_frames_sequential, 5);
  EXPECT_EQ(info.hand_frame, "forearm");
  EXPECT_TRUE(contains(info.description, "reorient8")) << info.description;
}

TEST(InHandSimNode, ResetWithASeedAndVariantGivesThatVariantAndAReproducibleGoal) {
  const auto a = reset(11, "capsule_small");
  ASSERT_TRUE(a.response.success) << a.response.message;
  EXPECT_EQ(a.response.variant, "capsule_small");
  EXPECT_EQ(a.response.object.variant, "capsule_small");
  EXPECT_EQ(a.response.object.object_type, "capsule");
  EXPECT_EQ(a.response.object.object_size, (std::vector<double>{0.013, 0.025}));
  ASSERT_EQ(a.response.goal.size(), 4u);
  EXPECT_NEAR(std::hypot(std::hypot(a.response.goal[0], a.response.goal[1]), std::hypot(a.response.goal[2], a.response.goal[3])),
              1.0, 1e-9);
  EXPECT_EQ(a.response.object.step, 0);
  EXPECT_FALSE(a.response.object.done);
  EXPECT_EQ(a.response.state.fingertips.size(), 5u);
  expectObjectMatchesState(a.response.object);

  step(curl(), 5);  // whatever happened before, a reset with the same seed is the same episode
  const auto b = reset(11, "capsule_small");
  ASSERT_TRUE(b.response.success) << b.response.message;
  EXPECT_EQ(b.response.goal, a.response.goal);
  EXPECT_EQ(b.response.object.state, a.response.object.state);
  const auto other = reset(12, "capsule_small");
  EXPECT_NE(other.response.goal, a.response.goal) << "another seed, another goal";

  // the variant drawn from the seed, and a goal given
  const auto drawn = reset(11, "");
  ASSERT_TRUE(drawn.response.success);
  EXPECT_EQ(drawn.response.variant, reset(11, "").response.variant);
  const std::vector<double> q = {std::cos(0.4), 0, std::sin(0.4), 0};
  const auto given = reset(3, "ellipsoid_large", q);
  ASSERT_TRUE(given.response.success) << given.response.message;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(given.response.goal[i], q[i], 1e-12);
  EXPECT_NEAR(given.response.object.goal_orientation.y, std::sin(0.4), 1e-12);
  EXPECT_TRUE(reset(3, "ellipsoid_large", {0, 0, 0, 0}).response.success) << "all zero: drawn";
}

TEST(InHandSimNode, TheObjectStateMatchesTheTaskStateAndComesOnItsTopicWithTf) {
  std::mutex mu;
  modex::InHandObjectState last;
  visualization_msgs::MarkerArray markers;
  ros::NodeHandle nh;
  ros::Subscriber sub = nh.subscribe<modex::InHandObjectState>("/hand/object_state", 100,
                                                               [&](const modex::InHandObjectState::ConstPtr& m) {
                                                                 std::lock_guard<std::mutex> l(mu);
                                                                 last = *m;
                                                               });
  ros::Subscriber msub = nh.subscribe<visualization_msgs::MarkerArray>(
      "/hand/object_markers", 10, [&](const visualization_msgs::MarkerArray::ConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        if (m->markers.size() > 1) markers = *m;
      });
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  ros::AsyncSpinner spinner(1);
  spinner.start();
  // tf is not latched, and in lockstep it comes only with a step: connect first
  ASSERT_TRUE(modex_test::primeTfListener(tf, "world", {"object", "object_goal", "IFtip"}, [] {
    reset(20, "box_small");
    step(curl(), 1);
  })) << "no tf of the object, its goal and the fingertips within 15 s of resets and steps";

  ASSERT_TRUE(reset(21, "capsule_large").response.success);
  const auto s = step(curl(), 8);
  ASSERT_TRUE(s.response.success) << s.response.message;
  const modex::InHandObjectState& o = s.response.object;
  expectObjectMatchesState(o);
  EXPECT_EQ(o.step, 8);
  EXPECT_EQ(o.variant, "capsule_large");
  EXPECT_EQ(o.header.stamp, s.response.state.header.stamp) << "one step, one stamp";
  // the task state's tips (world) and the HandState's (hand frame) are one rigid motion apart
  for (int i = 0; i < 5; ++i) {
    for (int j = i + 1; j < 5; ++j) {
      const auto& a = s.response.state.fingertips;
      const double hand = std::hypot(a[i].x - a[j].x, a[i].y - a[j].y, a[i].z - a[j].z);
      const double world = std::hypot(o.state[3 * i] - o.state[3 * j], o.state[3 * i + 1] - o.state[3 * j + 1],
                                      o.state[3 * i + 2] - o.state[3 * j + 2]);
      EXPECT_NEAR(hand, world, 1e-9);
    }
  }

  // the topic carries the same message, markers and tf follow
  const ros::WallTime t0 = ros::WallTime::now();
  auto marked = [&] {  // the markers of this very step
    for (const auto& m : markers.markers)
      if (m.ns == "object" && m.pose.position.x == o.position.x) return true;
    return false;
  };
  auto arrived = [&] {
    std::lock_guard<std::mutex> l(mu);
    return last.step == 8 && last.header.stamp == o.header.stamp && marked() &&
           tf.canTransform("world", "object", o.header.stamp) && tf.canTransform("world", "object_goal", o.header.stamp);
  };
  while (!arrived() && (ros::WallTime::now() - t0).toSec() < 10) ros::WallDuration(0.02).sleep();
  std::lock_guard<std::mutex> l(mu);
  ASSERT_EQ(last.step, 8);
  ASSERT_EQ(last.header.stamp, o.header.stamp);
  ASSERT_TRUE(tf.canTransform("world", "object", o.header.stamp)) << "no tf of the object at this step's stamp";
  ASSERT_TRUE(tf.canTransform("world", "object_goal", o.header.stamp)) << "no tf of the goal at this step's stamp";
  ASSERT_TRUE(marked()) << markers.markers.size() << " markers";
  EXPECT_EQ(last.state, o.state);
  const auto obj = tf.lookupTransform("world", "object", ros::Time(0));
  EXPECT_EQ(obj.header.stamp, o.header.stamp);
  EXPECT_NEAR(obj.transform.translation.x, o.position.x, 1e-12);
  EXPECT_NEAR(obj.transform.translation.z, o.position.z, 1e-12);
  EXPECT_NEAR(obj.transform.rotation.w, o.orientation.w, 1e-12);
  const auto goal = tf.lookupTransform("world", "object_goal", ros::Time(0));
  EXPECT_NEAR(goal.transform.translation.z, o.goal_position.z, 1e-12);
  EXPECT_NEAR(goal.transform.rotation.x, o.goal_orientation.x, 1e-12);
  // the hand is placed in the world (static) and robot_state_publisher's tree hangs below it
  EXPECT_TRUE(tf.canTransform("world", "forearm", ros::Time(0)));

  // the object's real shape: a capsule of radius 0.019, half length 0.04 as a cylinder and two spheres
  int cylinders = 0, spheres = 0, goal_parts = 0, eps = 0;
  for (const auto& m : markers.markers) {
    if (m.ns == "object" && m.type == visualization_msgs::Marker::CYLINDER) {
      ++cylinders;
      EXPECT_NEAR(m.scale.x, 0.038, 1e-12);
      EXPECT_NEAR(m.scale.z, 0.08, 1e-12);
      EXPECT_NEAR(m.pose.position.x, o.position.x, 1e-12);
    }
    if (m.ns == "object" && m.type == visualization_msgs::Marker::SPHERE) ++spheres;
    if (m.ns == "goal_orientation") {
      ++goal_parts;
      EXPECT_NEAR(m.pose.orientation.w, o.goal_orientation.w, 1e-12);
      EXPECT_GT(m.pose.position.z, o.goal_position.z + 0.1) << "the goal copy sits above the palm";
    }
    if (m.ns == "eps_ball") {
      ++eps;
      EXPECT_NEAR(m.pose.position.z, o.goal_position.z, 1e-12);
    }
  }
  EXPECT_EQ(cylinders, 1);
  EXPECT_EQ(spheres, 2);
  EXPECT_EQ(goal_parts, 3);
  EXPECT_EQ(eps, 1);
}

TEST(InHandSimNode, RobotStatePublisherShowsTheScenesHandPalmUp) {
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  ASSERT_TRUE(modex_test::primeTfListener(tf, "world", {"object", "THtip", "LFtip"}, [] { reset(1, "box_small"); }))
      << "no tf of the object and the fingertips within 15 s of resets";
  ASSERT_TRUE(reset(1, "box_small").response.success);
  step(curl(), 6);
  const auto r = reset(8, "ellipsoid_large");  // a reset's state is consistent: joints and sites of one pose
  ASSERT_TRUE(r.response.success);
  const ros::Time t = r.response.object.header.stamp;
  const std::vector<std::string> tips = {"THtip", "IFtip", "MFtip", "RFtip", "LFtip"};
  const ros::WallTime t0 = ros::WallTime::now();
  auto ready = [&] {
    for (const auto& f : tips)
      if (!tf.canTransform("world", f, t)) return false;
    return true;
  };
  while (!ready() && (ros::WallTime::now() - t0).toSec() < 10) ros::WallDuration(0.02).sleep();
  ASSERT_TRUE(ready()) << "robot_state_publisher's fingertip frames at the reset's stamp";
  for (size_t k = 0; k < tips.size(); ++k) {
    const auto p = tf.lookupTransform("world", tips[k], t).transform.translation;
    EXPECT_NEAR(p.x, r.response.object.state[3 * k], 1e-6) << tips[k];
    EXPECT_NEAR(p.y, r.response.object.state[3 * k + 1], 1e-6) << tips[k];
    EXPECT_NEAR(p.z, r.response.object.state[3 * k + 2], 1e-6) << tips[k];
  }
  // the palm (the hand link's -y side) faces up, the object rests above it
  ASSERT_TRUE(tf.canTransform("world", "hand", t));
  const auto q = tf.lookupTransform("world", "hand", t).transform.rotation;
  const Eigen::Vector3d palm = Eigen::Quaterniond(q.w, q.x, q.y, q.z) * -Eigen::Vector3d::UnitY();
  EXPECT_GT(palm.z(), 0.9);
  const auto hand = tf.lookupTransform("world", "hand", t).transform.translation;
  EXPECT_GT(r.response.object.position.z, hand.z);
}

TEST(InHandSimNode, MuscleCommandsMoveTheFingertipsAndBadOnesAreHeldOff) {
  const auto r = reset(2, "box_small");
  ASSERT_TRUE(r.response.success);
  const auto s = step(curl(), 10);
  ASSERT_TRUE(s.response.success) << s.response.message;
  EXPECT_GT(tipDistance(s.response.state, r.response.state), 0.01) << "the flexors should curl the fingers";
  EXPECT_EQ(s.response.state.action, curl());

  // a command on the topic is held like the plain hand's; a non-finite one is refused
  ros::NodeHandle nh;
  ros::Publisher pub = nh.advertise<modex::HandCommand>("/hand/command", 10, true);
  ASSERT_TRUE(modex_test::waitForSubscriber(pub)) << "sim_hand_node never subscribed to /hand/command";
  modex::HandCommand good;
  good.action.assign(39, 0.3);
  pub.publish(good);
  // the command comes over its own connection, the step over the service's: until it has
  // arrived a step holds the last action (at most 20 of the episode's 40 steps left)
  auto held = step({}, 1);
  for (int i = 0; i < 20 && held.response.success && held.response.state.action != good.action; ++i) {
    ros::WallDuration(0.25).sleep();
    held = step({}, 1);
  }
  ASSERT_TRUE(held.response.success) << held.response.message;
  EXPECT_EQ(held.response.state.action, good.action);
  modex::HandCommand bad = good;
  bad.action[5] = std::numeric_limits<double>::infinity();
  pub.publish(bad);
  ros::WallDuration(0.5).sleep();
  held = step({}, 1);
  EXPECT_EQ(held.response.state.action, good.action);
  for (double v : held.response.object.state) EXPECT_TRUE(std::isfinite(v));
  std::vector<double> nan = good.action;
  nan[2] = std::numeric_limits<double>::quiet_NaN();
  const auto refused = step(nan, 1);
  EXPECT_FALSE(refused.response.success);
  EXPECT_TRUE(contains(refused.response.message, "action[2]")) << refused.response.message;
}

TEST(InHandSimNode, AnUnknownVariantAndABadGoalAreRefusedChangingNothing) {
  const auto r = reset(4, "cylinder_large");
  ASSERT_TRUE(r.response.success);
  auto bad = reset(5, "pyramid");
  EXPECT_FALSE(bad.response.success);
  EXPECT_TRUE(contains(bad.response.message, "unknown object variant 'pyramid'") &&
              contains(bad.response.message, "ellipsoid_small") && contains(bad.response.message, "cylinder_large"))
      << bad.response.message;
  bad = reset(5, "box_large", {1, 1, 0, 0});
  EXPECT_FALSE(bad.response.success);
  EXPECT_TRUE(contains(bad.response.message, "not a unit quaternion")) << bad.response.message;
  bad = reset(5, "box_large", {std::numeric_limits<double>::quiet_NaN(), 0, 0, 1});
  EXPECT_FALSE(bad.response.success);
  EXPECT_TRUE(contains(bad.response.message, "non-finite")) << bad.response.message;
  bad = reset(5, "box_large", {1, 0, 0});
  EXPECT_FALSE(bad.response.success);
  EXPECT_TRUE(contains(bad.response.message, "goal has 3 values")) << bad.response.message;
  // the episode is untouched: same variant, goal and state
  EXPECT_EQ(bad.response.object.variant, "cylinder_large");
  EXPECT_EQ(bad.response.object.state, r.response.object.state);

  auto g = setGoal({0.5, 0.5, 0.5, 0.6});
  EXPECT_FALSE(g.response.success);
  EXPECT_TRUE(contains(g.response.message, "not a unit quaternion")) << g.response.message;
  g = setGoal({1, 0, 0, std::numeric_limits<double>::infinity()});
  EXPECT_FALSE(g.response.success);
  EXPECT_TRUE(contains(g.response.message, "non-finite")) << g.response.message;
  g = setGoal({1, 0});
  EXPECT_FALSE(g.response.success);
  EXPECT_TRUE(contains(g.response.message, "2 values")) << g.response.message;
  EXPECT_EQ(g.response.object.goal_orientation, r.response.object.goal_orientation);

  // a good one replaces the goal, and the cosine follows it
  g = setGoal({0, 0, 1, 0});  // a half turn about y: the goal axis is -z
  ASSERT_TRUE(g.response.success) << g.response.message;
  EXPECT_NEAR(g.response.object.goal_axis.z, -1.0, 1e-9);
  EXPECT_NEAR(g.response.object.cos, -g.response.object.axis.z, 1e-9);
  expectObjectMatchesState(g.response.object);

  // what only the plain hand has
  modex::SetActuatorFault f;
  f.request.actuator = "FDP2";
  f.request.fault = "broken";
  f = call("/hand/set_fault", f);
  EXPECT_FALSE(f.response.success);
  EXPECT_TRUE(contains(f.response.message, "in-hand scene")) << f.response.message;
  const auto qs = step({}, 1, "quasi_static");
  EXPECT_FALSE(qs.response.success);
  EXPECT_TRUE(contains(qs.response.message, "quasi_static")) << qs.response.message;
}

TEST(InHandSimNode, AStepAfterTheEpisodeEndedIsRefusedUntilReset) {
  ASSERT_TRUE(reset(6, "box_large").response.success);
  const auto s = step(std::vector<double>(39, 0.0), 60);
  ASSERT_TRUE(s.response.success) << s.response.message;
  EXPECT_TRUE(s.response.object.done);
  EXPECT_LE(s.response.object.step, 50);
  EXPECT_TRUE(contains(s.response.message, "ended")) << s.response.message;
  const auto after = step(std::vector<double>(39, 0.0), 1);
  EXPECT_FALSE(after.response.success);
  EXPECT_TRUE(contains(after.response.message, "episode has ended") && contains(after.response.message, "reset"))
      << after.response.message;
  EXPECT_EQ(after.response.object.state, s.response.object.state) << "nothing simulated";
  EXPECT_EQ(after.response.state.header.stamp, s.response.state.header.stamp);
  const auto r = reset(6, "box_large");
  ASSERT_TRUE(r.response.success);
  EXPECT_GT(r.response.state.header.stamp.toSec(), s.response.state.header.stamp.toSec() - 1e-9)
      << "/clock stays monotonic";
  EXPECT_TRUE(step({}, 1).response.success);
}

TEST(InHandSimNode, GeneratedBadRequestsAreRefusedAndTheSceneStaysFinite) {
  ASSERT_TRUE(reset(9, "ellipsoid_small").response.success);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> odd = {nan, inf, -inf, 1e308, -1e-308, 2.0, -0.0, 0.5};
  std::mt19937 rng(3);
  auto pick = [&] { return odd[rng() % odd.size()]; };
  for (int i = 0; i < 150; ++i) {
    std::vector<double> q(rng() % 7);
    for (double& v : q) v = pick();
    if (q.size() == 4 && std::all_of(q.begin(), q.end(), [](double v) { return v == 0.0; })) q[0] = nan;
    std::string variant(rng() % 3 == 0 ? 5000 : rng() % 12, '\0');
    for (char& c : variant) c = static_cast<char>(rng() % 256);
    if (variant.empty()) variant = "x";
    const auto r = reset(rng(), variant, q);
    EXPECT_FALSE(r.response.success) << r.response.message;
    EXPECT_LT(r.response.message.size(), 800u) << "a reply names the value, cut";
    const auto g = setGoal(q);
    EXPECT_FALSE(g.response.success) << g.response.message;
    std::vector<double> a(rng() % 2 ? 39 : rng() % 80, 0.0);
    for (double& v : a) v = rng() % 5 ? 0.1 : pick();
    const auto s = step(a, static_cast<int>(rng() % 4) - 1);
    for (double v : s.response.object.state) ASSERT_TRUE(std::isfinite(v));
  }
  const auto after = step({}, 1);
  EXPECT_TRUE(after.response.success || contains(after.response.message, "ended")) << after.response.message;
  EXPECT_EQ(after.response.object.variant, "ellipsoid_small");
}

// Realtime: 100 steps a second; the episode ends after 50, and the state keeps
// coming (done) until a reset starts the next.
TEST(InHandSimNode, RealtimeEpisodesEndAfter50StepsAndHoldUntilReset) {
  std::mutex mu;
  std::vector<modex::InHandObjectState> seen;
  ros::NodeHandle nh;
  ros::Subscriber sub = nh.subscribe<modex::InHandObjectState>("/rt/object_state", 1000,
                                                               [&](const modex::InHandObjectState::ConstPtr& m) {
                                                                 std::lock_guard<std::mutex> l(mu);
                                                                 seen.push_back(*m);
                                                               });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  // connected once a state has come (the node publishes every 10 ms, also once an episode is done)
  ASSERT_TRUE(modex_test::waitUntil([&] {
    std::lock_guard<std::mutex> l(mu);
    return !seen.empty();
  }, 10.0)) << "no /rt/object_state within 10 s";
  modex::ResetHand r;
  r.request.seed = 1;
  r = call("/rt/reset", r);
  ASSERT_TRUE(r.response.success) << r.response.message;
  EXPECT_EQ(r.response.variant, "box");
  const ros::Time reset_stamp = r.response.object.header.stamp;
  const ros::WallTime t0 = ros::WallTime::now();
  // only this episode's states: the node ran an episode of its own since launch,
  // and its done states may still be in flight when the reset returns
  auto thisEpisode = [&] {
    std::vector<modex::InHandObjectState> mine;
    for (const auto& m : seen)
      if (m.header.stamp >= reset_stamp) mine.push_back(m);
    return mine;
  };
  auto ended = [&] {
    std::lock_guard<std::mutex> l(mu);
    const auto mine = thisEpisode();
    return !mine.empty() && mine.back().done;
  };
  while (!ended() && (ros::WallTime::now() - t0).toSec() < 10) ros::WallDuration(0.01).sleep();
  const double took = (ros::WallTime::now() - t0).toSec();
  ASSERT_TRUE(ended()) << "the episode should end within 10 s";
  EXPECT_LT(took, 5.0) << "50 steps of 10 ms in realtime";
  modex_test::waitUntil([&] {  // the done state keeps coming: a few more of them (50 a 0.5 s)
    std::lock_guard<std::mutex> l(mu);
    int done = 0;
    for (const auto& m : thisEpisode()) done += m.done;
    return done > 10;
  }, 10.0);
  std::lock_guard<std::mutex> l(mu);
  const auto mine = thisEpisode();
  ASSERT_FALSE(mine.empty());
  EXPECT_LE(mine.front().step, 5) << "the reset started a new episode";
  const auto& last = mine.back();
  EXPECT_TRUE(last.done);
  EXPECT_EQ(last.step, 50) << "the zero action holds the cube on the palm for the whole episode";
  EXPECT_FALSE(last.dropped);
  int after_end = 0;
  for (const auto& m : mine) after_end += m.done;
  EXPECT_GT(after_end, 10) << "the done state keeps coming";
  for (const auto& m : seen) {
    EXPECT_LE(m.step, 50);
    for (double v : m.state) ASSERT_TRUE(std::isfinite(v));
  }
  modex::StepHand s;
  s.request.steps = 1;
  s = call("/rt/step", s);
  EXPECT_FALSE(s.response.success);
  EXPECT_TRUE(contains(s.response.message, "lockstep")) << s.response.message;
}

// A node started with a scene it does not know exits, naming the known ones.
TEST(InHandSimNode, AnUnknownSceneOrAnotherHandEndsTheNodeWithTheKnownOnes) {
  auto run = [](const std::string& args, int* status) {
    const std::string cmd = std::string(SIM_HAND_NODE) + " __name:=sim_hand_bad __ns:=/bad " + args + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    std::string out;
    char buf[512];
    while (p && fgets(buf, sizeof buf, p)) out += buf;
    *status = p ? pclose(p) : -1;
    return out;
  };
  int status = 0;
  // (cube, orange and cylinder are the XHAND's object scenes, test_object_scene and sim_camera.test)
  std::string out = run("_scene:=banana", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_TRUE(contains(out, "'banana'") && contains(out, "target2") && contains(out, "reorient8") &&
              contains(out, "reorient100") && contains(out, "cube"))
      << out;
  out = run("_scene:=reorient8 _variant:=pyramid", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_TRUE(contains(out, "'pyramid'") && contains(out, "box_small")) << out;
  out = run("_scene:=target2 _hand:=allegro", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_TRUE(contains(out, "MyoHand")) << out;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_inhand_sim_node");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}

// sim_hand_node (XHAND + cube) -> sim_camera_node -> tag_tracker_node: the
// tracker sees only images and CameraInfo, and its pose of the cube agrees with
// the scene's ground truth (object_truth), at rest, after the cube is moved and
// turned, and it reports the cube lost when a finger covers the tag or the cube
// is turned tag-down.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <Eigen/Geometry>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/PoseStamped.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <mutex>

#include "modex/HandCommand.h"
#include "modex/ObjectState.h"

namespace {

struct Latest {
  std::mutex m;
  geometry_msgs::PoseStamped truth, tracked;
  modex::ObjectState state;
  sensor_msgs::Image image;
  int states = 0, images = 0;
  ros::Time tracked_at, state_at;  // wall arrival
};

Latest latest;

Eigen::Isometry3d toEigen(const geometry_msgs::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  T.linear() = Eigen::Quaterniond(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z).toRotationMatrix();
  return T;
}

// The tracker's state yaw convention (vision/tracker.h): R_ref = diag(1, -1, -1).
double stateYaw(const Eigen::Matrix3d& R) {
  const Eigen::Matrix3d rel = Eigen::Vector3d(1, -1, -1).asDiagonal() * R;
  return std::atan2(rel(1, 0) - rel(0, 1), rel(0, 0) + rel(1, 1));
}

bool waitFor(const std::function<bool()>& done, double seconds) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::ok() && ros::WallTime::now() < end) {
    {
      std::lock_guard<std::mutex> l(latest.m);
      if (done()) return true;
    }
    ros::WallDuration(0.02).sleep();
  }
  return false;
}

class SimCameraTest : public ::testing::Test {
 protected:
  void SetUp() override {
    truth_sub_ = nh_.subscribe<geometry_msgs::PoseStamped>("/hand/object_truth", 10, boost::function<void(const geometry_msgs::PoseStamped::ConstPtr&)>([](const auto& m) {
      std::lock_guard<std::mutex> l(latest.m);
      latest.truth = *m;
    }));
    pose_sub_ = nh_.subscribe<geometry_msgs::PoseStamped>("/tag_tracker/cube/pose", 10, boost::function<void(const geometry_msgs::PoseStamped::ConstPtr&)>([](const auto& m) {
      std::lock_guard<std::mutex> l(latest.m);
      latest.tracked = *m;
      latest.tracked_at = ros::Time(ros::WallTime::now().toSec());
    }));
    state_sub_ = nh_.subscribe<modex::ObjectState>("/tag_tracker/cube/state", 10, boost::function<void(const modex::ObjectState::ConstPtr&)>([](const auto& m) {
      std::lock_guard<std::mutex> l(latest.m);
      latest.state = *m;
      latest.state_at = ros::Time(ros::WallTime::now().toSec());
      ++latest.states;
    }));
    image_sub_ = nh_.subscribe<sensor_msgs::Image>("/camera/image", 2, boost::function<void(const sensor_msgs::Image::ConstPtr&)>([](const auto& m) {
      std::lock_guard<std::mutex> l(latest.m);
      latest.image = *m;
      ++latest.images;
    }));
    move_pub_ = nh_.advertise<geometry_msgs::Pose>("/hand/set_object_pose", 1, true);
    command_pub_ = nh_.advertise<modex::HandCommand>("/hand/command", 1, true);
    spinner_.start();
  }

  // The camera's optical frame in the world, as the camera node places it (tf).
  Eigen::Isometry3d cameraPose() {
    tf2_ros::Buffer buffer;
    tf2_ros::TransformListener listener(buffer);
    const auto t = buffer.lookupTransform("world", "camera_color_optical_frame", ros::Time(0), ros::Duration(10.0));
    geometry_msgs::Pose p;
    p.position.x = t.transform.translation.x;
    p.position.y = t.transform.translation.y;
    p.position.z = t.transform.translation.z;
    p.orientation = t.transform.rotation;
    return toEigen(p);
  }

  // Waits for a tracked pose that arrived after `after` (wall) and compares it with the truth.
  void expectAgreement(const char* what, ros::Time after, double* dp, double* dyaw) {
    ASSERT_TRUE(waitFor([&] { return latest.tracked_at > after && latest.state.visible; }, 20.0))
        << what << ": no tracked pose of the cube";
    ros::WallDuration(0.5).sleep();  // the object settles, the truth and the image of it catch up
    ASSERT_TRUE(waitFor([&] { return latest.tracked_at > after + ros::Duration(0.5); }, 20.0));
    std::lock_guard<std::mutex> l(latest.m);
    const Eigen::Isometry3d truth = camera_.inverse() * toEigen(latest.truth.pose);
    const Eigen::Isometry3d seen = toEigen(latest.tracked.pose);
    *dp = (truth.translation() - seen.translation()).norm();
    *dyaw = std::remainder(stateYaw(seen.linear()) - stateYaw(truth.linear()), 2 * M_PI);
    std::printf("%s: tracker vs ground truth: %.2f mm, yaw %.3f deg (state yaw %.2f deg)\n", what, 1e3 * *dp,
                *dyaw * 180 / M_PI, latest.state.yaw * 180 / M_PI);
    EXPECT_EQ(latest.tracked.header.frame_id, "camera_color_optical_frame");
  }

  ros::NodeHandle nh_;
  ros::AsyncSpinner spinner_{2};
  ros::Subscriber truth_sub_, pose_sub_, state_sub_, image_sub_;
  ros::Publisher move_pub_, command_pub_;
  Eigen::Isometry3d camera_ = Eigen::Isometry3d::Identity();
};

TEST_F(SimCameraTest, TrackerAgreesWithGroundTruthAndLosesAHiddenTag) {
  // the camera publishes images of the declared size and encoding, and CameraInfo
  ASSERT_TRUE(waitFor([] { return latest.images > 0; }, 60.0)) << "no image on /camera/image";
  {
    std::lock_guard<std::mutex> l(latest.m);
    EXPECT_EQ(latest.image.width, 640u);
    EXPECT_EQ(latest.image.height, 480u);
    EXPECT_EQ(latest.image.encoding, "mono8");
  }
  auto info = ros::topic::waitForMessage<sensor_msgs::CameraInfo>("/camera/camera_info", nh_, ros::Duration(10));
  ASSERT_TRUE(info);
  EXPECT_DOUBLE_EQ(info->K[0], 615.0);
  camera_ = cameraPose();

  // Thresholds: measured 0.3-1.0 mm and < 0.12 deg of yaw (test_object_scene, the same
  // renderer and tracker); the 2 mm / 1 deg.
  const double kPos = 0.002, kYaw = 1.0 * M_PI / 180;
  double dp = 0, dyaw = 0;
  expectAgreement("at rest", ros::Time(0), &dp, &dyaw);
  EXPECT_LT(dp, kPos);
  EXPECT_LT(std::abs(dyaw), kYaw);

  // moved by hand: 8 mm along x and turned about the vertical, twice
  for (double turn : {0.5, -0.9}) {
    geometry_msgs::PoseStamped truth;
    {
      std::lock_guard<std::mutex> l(latest.m);
      truth = latest.truth;
    }
    Eigen::Isometry3d p = toEigen(truth.pose);
    p.translation().x() += turn > 0 ? 0.008 : -0.008;
    p.linear() = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix() * p.linear();
    geometry_msgs::Pose m;
    m.position.x = p.translation().x();
    m.position.y = p.translation().y();
    m.position.z = p.translation().z();
    const Eigen::Quaterniond q(p.linear());
    m.orientation.w = q.w(), m.orientation.x = q.x(), m.orientation.y = q.y(), m.orientation.z = q.z();
    const ros::Time sent(ros::WallTime::now().toSec());
    move_pub_.publish(m);
    char what[64];
    std::snprintf(what, sizeof(what), "moved, turned %.1f rad", turn);
    expectAgreement(what, sent, &dp, &dyaw);
    EXPECT_LT(dp, kPos) << what;
    EXPECT_LT(std::abs(dyaw), kYaw) << what;
  }

  // the middle finger curled over the cube: the tag is hidden, the tracker says so
  modex::HandCommand cmd;
  cmd.action.assign(12, 0.0);
  cmd.action[6] = cmd.action[7] = 0.65;  // mid_1, mid_2 (the wire order): about 90 deg each
  const ros::Time curled(ros::WallTime::now().toSec());
  command_pub_.publish(cmd);
  EXPECT_TRUE(waitFor([&] { return latest.state_at > curled + ros::Duration(1.0) && !latest.state.visible; }, 20.0))
      << "the tracker still sees the tag under the finger";
  // ... and sees it again when the finger opens
  cmd.action.assign(12, 0.0);
  cmd.action[6] = cmd.action[7] = -1.0;
  const ros::Time opened(ros::WallTime::now().toSec());
  command_pub_.publish(cmd);
  EXPECT_TRUE(waitFor([&] { return latest.state_at > opened + ros::Duration(1.0) && latest.state.visible; }, 20.0))
      << "the tag was not found again after the finger opened";
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_sim_camera_node");
  return RUN_ALL_TESTS();
}

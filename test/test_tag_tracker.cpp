// rostest for tag_tracker_node: synthetic images and CameraInfo in, as a camera
// driver would send them; PoseStamped, tf and the object state out, checked
// against the pose the image was rendered from; bad input must not stop it.
#include <cv_bridge/cv_bridge.h>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <opencv2/imgproc.hpp>

#include <functional>
#include <map>

#include "modex/ObjectState.h"
#include "modex/vision/render.h"

using namespace modex::vision;

namespace {

constexpr double kDeg = M_PI / 180.0;
const std::string kFrame = "test_camera_color_optical_frame";

CameraModel camera() { return CameraModel::pinhole(640, 480, 610, 610, 319.5, 239.5); }

// The scene: the orange's tag (id 20), the cube's top tag (id 0) and a tag
// that is in no config (id 99). The cylinder is not in view.
const Eigen::Isometry3d kOrange = facingPose({-0.06, 0.03, 0.40}, 35 * kDeg, 20 * kDeg);
const Eigen::Isometry3d kCubeTopTag = facingPose({0.07, -0.02, 0.45}, -60 * kDeg, 0, 25 * kDeg);

cv::Mat sceneImage() {
  RenderOptions ro;
  ro.noise_sigma = 3;
  ro.blur_sigma = 0.7;
  return renderTags(camera(), {{"tag36h11", 20, 0.025, kOrange}, {"tag36h11", 0, 0.04, kCubeTopTag},
                               {"tag36h11", 99, 0.03, facingPose({0.0, 0.12, 0.5}, 0.0)}},
                    ro);
}

sensor_msgs::CameraInfo info(const CameraModel& c) {
  sensor_msgs::CameraInfo m;
  m.header.frame_id = kFrame;
  m.width = c.width;
  m.height = c.height;
  m.distortion_model = "plumb_bob";
  m.D = {0, 0, 0, 0, 0};
  for (int i = 0; i < 9; ++i) m.K[i] = c.K.val[i];
  m.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.P = {c.K(0, 0), 0, c.K(0, 2), 0, 0, c.K(1, 1), c.K(1, 2), 0, 0, 0, 1, 0};
  return m;
}

class TrackerIO : public ::testing::Test {
 protected:
  void SetUp() override {
    image_pub_ = nh_.advertise<sensor_msgs::Image>("/test_camera/color/image_raw", 5);
    info_pub_ = nh_.advertise<sensor_msgs::CameraInfo>("/test_camera/color/camera_info", 5);
    for (const std::string name : {"orange", "cube", "cylinder"}) {
      subs_.push_back(nh_.subscribe<geometry_msgs::PoseStamped>("/tag_tracker/" + name + "/pose", 10,
                                                                [this, name](const geometry_msgs::PoseStamped::ConstPtr& m) {
                                                                  poses_[name] = *m;
                                                                  ++pose_count_[name];
                                                                }));
      subs_.push_back(nh_.subscribe<modex::ObjectState>("/tag_tracker/" + name + "/state", 10,
                                                        [this, name](const modex::ObjectState::ConstPtr& m) {
                                                          states_[name] = *m;
                                                          ++state_count_[name];
                                                        }));
    }
    subs_.push_back(nh_.subscribe<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics", 10, [this](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
          for (const auto& s : m->status) {
            if (s.name.find("tag tracker") == std::string::npos) continue;
            for (const auto& kv : s.values) diag_[kv.key] = kv.value;
          }
        }));
  }

  // Publishes info + image at 10 Hz until done() or the timeout; true if done.
  bool publishUntil(const std::function<sensor_msgs::ImagePtr()>& image, const std::function<bool()>& done,
                    double timeout = 20.0, const sensor_msgs::CameraInfo& ci = info(camera())) {
    const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(timeout);
    while (ros::ok() && ros::WallTime::now() < end) {
      sensor_msgs::ImagePtr im = image();
      im->header.stamp = ros::Time::now();
      im->header.frame_id = kFrame;
      sensor_msgs::CameraInfo c = ci;
      c.header.stamp = im->header.stamp;
      info_pub_.publish(c);
      ros::WallDuration(0.01).sleep();  // the info first, as drivers do
      image_pub_.publish(im);
      for (int i = 0; i < 10; ++i) {
        ros::spinOnce();
        ros::WallDuration(0.01).sleep();
      }
      if (done()) return true;
    }
    return false;
  }

  static sensor_msgs::ImagePtr mono(const cv::Mat& im) { return cv_bridge::CvImage(std_msgs::Header(), "mono8", im).toImageMsg(); }

  long diagCount(const std::string& key) { return diag_.count(key) ? std::stol(diag_[key]) : -1; }

  ros::NodeHandle nh_;
  ros::Publisher image_pub_, info_pub_;
  std::vector<ros::Subscriber> subs_;
  std::map<std::string, geometry_msgs::PoseStamped> poses_;
  std::map<std::string, modex::ObjectState> states_;
  std::map<std::string, int> pose_count_, state_count_;
  std::map<std::string, std::string> diag_;
};

void expectPose(const geometry_msgs::PoseStamped& m, const Eigen::Isometry3d& truth, double pos_tol, double rot_tol) {
  EXPECT_EQ(m.header.frame_id, kFrame);
  const Eigen::Vector3d p(m.pose.position.x, m.pose.position.y, m.pose.position.z);
  EXPECT_LT((p - truth.translation()).norm(), pos_tol) << "position " << p.transpose();
  const Eigen::Quaterniond q(m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z);
  EXPECT_NEAR(q.norm(), 1.0, 1e-9);
  EXPECT_LT(Eigen::AngleAxisd(q.toRotationMatrix().transpose() * truth.linear()).angle(), rot_tol);
}

}  // namespace

TEST_F(TrackerIO, PosesTfAndStateOfTheSceneArrive) {
  const cv::Mat im = sceneImage();
  ASSERT_TRUE(publishUntil([&] { return mono(im); },
                           [&] { return pose_count_["orange"] > 2 && pose_count_["cube"] > 2 && state_count_["cylinder"] > 2; },
                           30.0))
      << "no poses from tag_tracker_node";
  expectPose(poses_["orange"], kOrange, 0.003, 3 * kDeg);
  // the cube's pose is its centre, 25 mm behind its top tag (config/tags/objects.yaml)
  Eigen::Isometry3d tag_in_cube = Eigen::Isometry3d::Identity();
  tag_in_cube.translation() = Eigen::Vector3d(0, 0, 0.025);
  const Eigen::Isometry3d cube = kCubeTopTag * tag_in_cube.inverse();
  expectPose(poses_["cube"], cube, 0.004, 3 * kDeg);
  EXPECT_EQ(pose_count_["cylinder"], 0);  // not in view: no pose ...

  const auto& so = states_["orange"];
  EXPECT_TRUE(so.visible);
  EXPECT_EQ(so.name, "orange");
  EXPECT_EQ(so.header.frame_id, kFrame);
  const CameraModel cam = camera();
  EXPECT_NEAR(so.u, (610 * -0.06 / 0.40 + 319.5 + 0.5) / 640, 0.002);
  EXPECT_NEAR(so.v, (610 * 0.03 / 0.40 + 239.5 + 0.5) / 480, 0.002);
  EXPECT_NEAR(so.yaw, 35 * kDeg, 0.5 * kDeg);
  const auto& sc = states_["cube"];
  EXPECT_TRUE(sc.visible);
  const cv::Point2d uv = normalisedImagePosition(cube.translation(), cam);
  EXPECT_NEAR(sc.u, uv.x, 0.002);
  EXPECT_NEAR(sc.v, uv.y, 0.002);
  EXPECT_NEAR(sc.yaw, -60 * kDeg, 0.5 * kDeg);
  EXPECT_FALSE(states_["cylinder"].visible);  // ... but a state saying it is not seen

  // tf: camera frame -> each object seen
  tf2_ros::Buffer buffer;
  tf2_ros::TransformListener listener(buffer);
  geometry_msgs::TransformStamped t;
  ASSERT_TRUE(publishUntil([&] { return mono(im); },
                           [&] {
                             try {
                               t = buffer.lookupTransform(kFrame, "orange", ros::Time(0));
                               return true;
                             } catch (const tf2::TransformException&) {
                               return false;
                             }
                           }))
      << "no tf " << kFrame << " -> orange";
  EXPECT_NEAR(t.transform.translation.x, kOrange.translation().x(), 0.003);
  EXPECT_NEAR(t.transform.translation.y, kOrange.translation().y(), 0.003);
  EXPECT_NEAR(t.transform.translation.z, kOrange.translation().z(), 0.003);
  EXPECT_NO_THROW(buffer.lookupTransform(kFrame, "cube", ros::Time(0)));

  // the unknown tag 99 is counted and reported
  ASSERT_TRUE(publishUntil([&] { return mono(im); }, [&] { return diagCount("unknown tag sightings") > 0; }));
  EXPECT_NE(diag_["unknown tag ids"].find("99"), std::string::npos) << diag_["unknown tag ids"];
}

TEST_F(TrackerIO, DebugImageShowsTheDetections) {
  sensor_msgs::Image debug;
  int count = 0;
  ros::Subscriber sub = nh_.subscribe<sensor_msgs::Image>("/tag_tracker/debug_image", 2, [&](const sensor_msgs::Image::ConstPtr& m) {
    debug = *m;
    ++count;
  });
  const cv::Mat im = sceneImage();
  ASSERT_TRUE(publishUntil([&] { return mono(im); }, [&] { return count > 0; })) << "no debug image while subscribed";
  EXPECT_EQ(debug.encoding, "bgr8");
  EXPECT_EQ(debug.width, 640u);
  EXPECT_EQ(debug.height, 480u);
  const cv::Mat bgr = cv_bridge::toCvCopy(debug, "bgr8")->image;
  // known tags are outlined in green, the unknown one in red: neither colour is in a grey scene
  cv::Mat green, red;
  cv::inRange(bgr, cv::Scalar(0, 180, 0), cv::Scalar(80, 255, 80), green);
  cv::inRange(bgr, cv::Scalar(0, 0, 200), cv::Scalar(60, 60, 255), red);
  EXPECT_GT(cv::countNonZero(green), 100);
  EXPECT_GT(cv::countNonZero(red), 50);
}

TEST_F(TrackerIO, ColourImagesWork) {
  cv::Mat bgr;
  cv::cvtColor(sceneImage(), bgr, cv::COLOR_GRAY2BGR);
  ASSERT_TRUE(publishUntil([&] { return cv_bridge::CvImage(std_msgs::Header(), "bgr8", bgr).toImageMsg(); },
                           [&] { return pose_count_["orange"] > 1; }));
  expectPose(poses_["orange"], kOrange, 0.003, 3 * kDeg);
}

TEST_F(TrackerIO, BadImagesAndCameraInfoAreRefusedNotFatal) {
  const cv::Mat im = sceneImage();
  // an encoding the tracker does not read, and one cv_bridge does not know
  ASSERT_TRUE(publishUntil(
      [&] {
        cv::Mat yuv(480, 640, CV_8UC2, cv::Scalar(128, 128));
        return cv_bridge::CvImage(std_msgs::Header(), "yuv422", yuv).toImageMsg();
      },
      [&] { return diagCount("images refused: encoding or data") >= 3; }))
      << "refused images not counted";
  const long refused = diagCount("images refused: encoding or data");
  ASSERT_TRUE(publishUntil(
      [&] {
        auto m = mono(im);
        m->encoding = "no_such_encoding";
        return m;
      },
      [&] { return diagCount("images refused: encoding or data") >= refused + 3; }));
  // data shorter than height x step says
  ASSERT_TRUE(publishUntil(
      [&] {
        auto m = mono(im);
        m->data.resize(100);
        return m;
      },
      [&] { return diagCount("images refused: encoding or data") >= refused + 6; }));
  // an image of another size than the CameraInfo
  ASSERT_TRUE(publishUntil([&] { return mono(cv::Mat(240, 320, CV_8UC1, cv::Scalar(90))); },
                           [&] { return diagCount("frames skipped: tracker error") >= 2; }));
  // an all-zero CameraInfo (an uncalibrated camera): refused, images dropped
  sensor_msgs::CameraInfo zero = info(camera());
  zero.K.fill(0.0);
  ASSERT_TRUE(publishUntil([&] { return mono(im); },
                           [&] { return diagCount("CameraInfo refused") >= 2 && diagCount("images dropped: no CameraInfo") >= 2; },
                           20.0, zero));
  // and it still tracks once the input is good again
  pose_count_.clear();
  ASSERT_TRUE(publishUntil([&] { return mono(im); }, [&] { return pose_count_["orange"] > 1; }))
      << "the node stopped tracking after bad input";
  expectPose(poses_["orange"], kOrange, 0.003, 3 * kDeg);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_tag_tracker");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}

// rostest for tag_tracker_node: synthetic images and CameraInfo in, as a camera
// driver would send them; PoseStamped, tf and the object state out, checked
// against the pose the image was rendered from; bad input must not stop it.
#include <boost/make_shared.hpp>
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

#include <algorithm>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <utility>
#include <vector>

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

void expectPose(const geometry_msgs::PoseStamped& m, const Eigen::Isometry3d& truth, double pos_tol, double rot_tol) {
  EXPECT_EQ(m.header.frame_id, kFrame);
  const Eigen::Vector3d p(m.pose.position.x, m.pose.position.y, m.pose.position.z);
  EXPECT_LT((p - truth.translation()).norm(), pos_tol) << "position " << p.transpose();
  const Eigen::Quaterniond q(m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z);
  EXPECT_NEAR(q.norm(), 1.0, 1e-9);
  EXPECT_LT(Eigen::AngleAxisd(q.toRotationMatrix().transpose() * truth.linear()).angle(), rot_tol);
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
        "/diagnostics", 50, [this](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
          for (const auto& s : m->status) {
            Diag& d = s.name == "tag_tracker: tag tracker" ? main_ : s.name == "tag_tracker_d15: tag tracker" ? d15_ : other_;
            for (const auto& kv : s.values) d.values[kv.key] = kv.value;
            d.level = s.level;
            d.message = s.message;
            ++d.count;
          }
        }));
    // the second tracker (decimation 1.5, apriltag's odd case) is only watched for being alive
    subs_.push_back(nh_.subscribe<geometry_msgs::PoseStamped>("/tag_tracker_d15/orange/pose", 10,
                                                              [this](const geometry_msgs::PoseStamped::ConstPtr&) { ++d15_poses_; }));
  }

  struct Diag {
    std::map<std::string, std::string> values;
    int level = -1;
    std::string message;
    int count = 0;
  };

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

  long diagCount(const std::string& key) { return main_.values.count(key) ? std::stol(main_.values[key]) : -1; }
  std::string diagValue(const std::string& key) { return main_.values.count(key) ? main_.values[key] : ""; }

  // Publishes the scene until the node gives poses again: it is alive and tracking.
  void expectTracking(const std::string& after) {
    pose_count_.clear();
    const cv::Mat im = sceneImage();
    ASSERT_TRUE(publishUntil([&] { return mono(im); }, [&] { return pose_count_["orange"] > 1; }))
        << "the node stopped tracking after " << after;
    expectPose(poses_["orange"], kOrange, 0.003, 3 * kDeg);
  }

  // One image message with the given header fields and data length (bytes set to a ramp).
  static sensor_msgs::ImagePtr raw(const std::string& encoding, uint32_t width, uint32_t height, uint32_t step, size_t bytes) {
    auto m = boost::make_shared<sensor_msgs::Image>();
    m->encoding = encoding;
    m->width = width;
    m->height = height;
    m->step = step;
    m->data.resize(bytes);
    for (size_t i = 0; i < bytes; ++i) m->data[i] = static_cast<uint8_t>(i * 37);
    return m;
  }

  // Publishes `image` (with the 640x480 CameraInfo unless given) until the
  // total under `key` grew by n and the latest refusal names `part`.
  void expectRefused(const std::function<sensor_msgs::ImagePtr()>& image, const std::string& key, const std::string& part,
                     const sensor_msgs::CameraInfo& ci = info(camera()), long n = 2) {
    const long before = std::max(0L, diagCount(key));
    EXPECT_TRUE(publishUntil(image,
                             [&] {
                               return diagCount(key) >= before + n &&
                                      diagValue("latest image refusal").find(part) != std::string::npos;
                             },
                             15.0, ci))
        << key << " = " << diagCount(key) << " (was " << before << "); latest image refusal: '" << diagValue("latest image refusal")
        << "', expected to name '" << part << "'";
  }

  ros::NodeHandle nh_;
  ros::Publisher image_pub_, info_pub_;
  std::vector<ros::Subscriber> subs_;
  std::map<std::string, geometry_msgs::PoseStamped> poses_;
  std::map<std::string, modex::ObjectState> states_;
  std::map<std::string, int> pose_count_, state_count_;
  Diag main_, d15_, other_;
  int d15_poses_ = 0;
};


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
  EXPECT_NE(diagValue("unknown tag ids").find("99"), std::string::npos) << diagValue("unknown tag ids");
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
  expectRefused(
      [&] {
        cv::Mat yuv(480, 640, CV_8UC2, cv::Scalar(128, 128));
        return cv_bridge::CvImage(std_msgs::Header(), "yuv422", yuv).toImageMsg();
      },
      "images refused: encoding", "'yuv422' is not supported");
  expectRefused(
      [&] {
        auto m = mono(im);
        m->encoding = "no_such_encoding";
        return m;
      },
      "images refused: encoding", "'no_such_encoding'");
  // data shorter than height x step says
  expectRefused(
      [&] {
        auto m = mono(im);
        m->data.resize(100);
        return m;
      },
      "images refused: step or data size", "data has 100 bytes but height x step = 480 x 640 = 307200");
  // an image of another size than the CameraInfo
  expectRefused([&] { return mono(cv::Mat(240, 320, CV_8UC1, cv::Scalar(90))); }, "images refused: size differs from CameraInfo",
                "320x240 but the CameraInfo is 640x480");
  // an all-zero CameraInfo (an uncalibrated camera): refused, images dropped
  sensor_msgs::CameraInfo zero = info(camera());
  zero.K.fill(0.0);
  ASSERT_TRUE(publishUntil([&] { return mono(im); },
                           [&] { return diagCount("CameraInfo refused") >= 2 && diagCount("images dropped: no CameraInfo") >= 2; },
                           20.0, zero));
  expectTracking("bad encodings, short data, a wrong size and an all-zero CameraInfo");
}

// The sizes that killed the node inside apriltag (SIGSEGV, assertion abort)
// and the layouts that passed a 32-bit size check, each refused before any
// byte is read, with the reason named; tracking goes on after each.
TEST_F(TrackerIO, ImagesTooSmallTooLargeOrMisdescribedAreRefusedBeforeTheDetector) {
  const std::string size = "images refused: size out of range", data = "images refused: step or data size";
  // with data that matches, so that only the size is wrong (decimation 2 in the config)
  for (const auto& [w, h] : std::vector<std::pair<uint32_t, uint32_t>>{{1, 1}, {2, 2}, {640, 2}, {640, 4}, {3, 480}}) {
    expectRefused([&, w = w, h = h] { return mono(cv::Mat(h, w, CV_8UC1, cv::Scalar(128))); }, size,
                  std::to_string(w) + "x" + std::to_string(h) + " is too small");
  }
  // the same small sizes with a CameraInfo of their size: the CameraInfo is refused, naming the size
  for (const auto& [w, h] : std::vector<std::pair<uint32_t, uint32_t>>{{1, 1}, {2, 2}, {640, 2}, {640, 4}}) {
    sensor_msgs::CameraInfo small = info(CameraModel::pinhole(w, h, 610, 610, (w - 1) / 2.0, (h - 1) / 2.0));
    const long before = diagCount("CameraInfo refused");
    EXPECT_TRUE(publishUntil([w = w, h = h] { return mono(cv::Mat(h, w, CV_8UC1, cv::Scalar(128))); },
                             [&] {
                               return diagCount("CameraInfo refused") >= before + 2 &&
                                      diagValue("latest CameraInfo refusal").find("too small") != std::string::npos;
                             },
                             15.0, small))
        << w << "x" << h << ": " << diagValue("latest CameraInfo refusal");
  }
  expectTracking("images and CameraInfos too small for apriltag");
  // 65535 and more (apriltag asserts at 32768 after decimation), with little data: the size is refused first
  expectRefused([] { return raw("mono8", 65535, 480, 65535, 100); }, size, "65535x480 is too large");
  expectRefused([] { return raw("mono8", 640, 65535, 640, 100); }, size, "640x65535 is too large");
  expectRefused([] { return raw("mono8", 70000, 70000, 70000, 0); }, size, "70000x70000 is too large");
  // height x step = 2^32 wraps to 0 in 32 bits: with no data a 32-bit check would pass it
  expectRefused([] { return raw("mono8", 8192, 8192, 524288, 0); }, data, "= 4294967296");
  expectRefused([] { return raw("mono8", 640, 480, 4294967295u, 640 * 480); }, data, "x 4294967295 = ");
  // rows shorter than the pixels, and half a 16-bit channel
  expectRefused([] { return raw("bgr8", 640, 480, 640, 640 * 480); }, data, "step 640 is shorter than a row: width 640 x 3");
  expectRefused([] { return raw("mono16", 640, 480, 1281, 1281 * 480); }, data, "not a whole number of 2-byte channels");
  // more data than height x step
  expectRefused([] { return raw("mono8", 640, 480, 640, 640 * 480 + 7); }, data, "data has 307207 bytes");
  expectTracking("images too large or with a step or data size that does not add up");
}

// A CameraInfo of size 0x0 is invalid (not "unknown", which turned the size
// check off), as are non-finite or non-positive focal lengths and a D that
// does not fit its distortion model.
TEST_F(TrackerIO, InvalidCameraInfoIsRefusedWithTheReason) {
  const cv::Mat im = sceneImage();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  auto withInfo = [](const std::function<void(sensor_msgs::CameraInfo&)>& change) {
    sensor_msgs::CameraInfo c = info(camera());
    change(c);
    return c;
  };
  const std::vector<std::pair<sensor_msgs::CameraInfo, std::string>> cases = {
      {withInfo([](auto& c) { c.width = c.height = 0; }), "image size 0x0"},
      {withInfo([](auto& c) { c.width = 0; }), "image size 0x480"},
      {withInfo([&](auto& c) { c.K[0] = nan; }), "K[0] = nan is not finite"},
      {withInfo([&](auto& c) { c.K[4] = inf; }), "K[4] = inf is not finite"},
      {withInfo([&](auto& c) { c.K[2] = -inf; }), "K[2] = -inf is not finite"},
      {withInfo([](auto& c) { c.K[0] = -610; }), "fx = -610"},
      {withInfo([](auto& c) { c.K[4] = 0; }), "fy = 0"},
      {withInfo([](auto& c) { c.D = {0.1, 0.2, 0.3}; }), "'plumb_bob' has 5 coefficients, D has 3"},
      {withInfo([](auto& c) { c.distortion_model = "rational_polynomial"; }), "'rational_polynomial' has 8 coefficients, D has 5"},
      {withInfo([&](auto& c) { c.D[1] = nan; }), "D[1] = nan is not finite"},
      {withInfo([](auto& c) { c.distortion_model = "equidistant"; }), "'equidistant' (expected plumb_bob or rational_polynomial)"},
      {withInfo([](auto& c) { c.width = 70000; }), "image size 70000x480"},
  };
  for (const auto& [ci, part] : cases) {
    const long before = diagCount("CameraInfo refused");
    EXPECT_TRUE(publishUntil([&] { return mono(im); },
                             [&, part = part] {
                               return diagCount("CameraInfo refused") >= before + 2 &&
                                      diagValue("latest CameraInfo refusal").find(part) != std::string::npos &&
                                      main_.level == diagnostic_msgs::DiagnosticStatus::ERROR &&
                                      main_.message.find(part) != std::string::npos;
                             },
                             15.0, ci))
        << "expected '" << part << "'; latest CameraInfo refusal: '" << diagValue("latest CameraInfo refusal")
        << "', status " << main_.level << " '" << main_.message << "'";
  }
  EXPECT_GT(diagCount("images dropped: no CameraInfo"), 0);  // while the CameraInfo was invalid
  expectTracking("invalid CameraInfos");
}

// The status says what happens now: WARN while refusals are recent (with the
// reason), OK again once the window (2 s in tag_tracker.test) has only good frames.
TEST_F(TrackerIO, DiagnosticsWarnWhileRefusalsAreRecentAndRecover) {
  using diagnostic_msgs::DiagnosticStatus;
  const cv::Mat im = sceneImage();
  auto status = [&] { return std::to_string(main_.level) + " '" + main_.message + "'"; };
  ASSERT_TRUE(publishUntil([&] { return mono(im); },
                           [&] { return main_.level == DiagnosticStatus::OK && main_.message.find("none refused") != std::string::npos; }))
      << "not OK while tracking good frames: " << status();
  EXPECT_NE(main_.message.find("tracking: "), std::string::npos) << status();
  // a few bad images: WARN, naming the latest reason
  int bad = 0;
  ASSERT_TRUE(publishUntil([&] { return ++bad <= 3 ? mono(cv::Mat(2, 640, CV_8UC1, cv::Scalar(0))) : mono(im); },
                           [&] { return main_.level == DiagnosticStatus::WARN && main_.message.find("too small") != std::string::npos; }))
      << "no WARN after refused images: " << status();
  EXPECT_NE(main_.message.find("images refused in the last 2 s"), std::string::npos) << status();
  const ros::WallTime warned = ros::WallTime::now();
  // good frames only: OK again once the refusals left the window, and not long before
  ASSERT_TRUE(publishUntil([&] { return mono(im); }, [&] { return main_.level == DiagnosticStatus::OK; }, 10.0))
      << "still not OK after good frames: " << status();
  const double after = (ros::WallTime::now() - warned).toSec();
  EXPECT_GT(after, 0.5) << "the refusals were forgotten at once";
  EXPECT_LT(after, 4.5) << "OK only long after the window";
  EXPECT_GE(diagCount("images refused: size out of range"), 3);  // the totals stay
  // no images at all: not OK (nothing is being tracked), once the 2 s window has passed
  const ros::WallTime quiet_start = ros::WallTime::now();
  while ((ros::WallTime::now() - quiet_start).toSec() < 10 &&
         !(main_.level == DiagnosticStatus::WARN && main_.message.find("no image in the last 2 s") != std::string::npos)) {
    ros::spinOnce();
    ros::WallDuration(0.02).sleep();
  }
  EXPECT_GT((ros::WallTime::now() - quiet_start).toSec(), 1.5) << "warned before the window had passed";
  EXPECT_EQ(main_.level, DiagnosticStatus::WARN) << status();
  EXPECT_NE(main_.message.find("no image in the last 2 s"), std::string::npos) << status();
  expectTracking("a pause in the images");
}

namespace {

// Generated camera input of every kind a driver, a bag or an attacker could send.
class Generator {
 public:
  explicit Generator(uint32_t seed) : rng_(seed) {}

  uint32_t side() {
    static const uint32_t kSides[] = {0, 1, 2, 3, 4, 5, 7, 8, 14, 15, 16, 17, 31, 64, 480, 640, 8192, 8193, 32767, 32768,
                                      65534, 65535, 65536, 70000, 1u << 31, 4294967295u};
    return pick(0, 3) == 0 ? pick(0, 100) : kSides[pick(0, sizeof(kSides) / sizeof(kSides[0]) - 1)];
  }

  std::string encoding() {
    static const std::vector<std::string> kEncodings = {
        "mono8", "8UC1", "mono16", "bgr8", "rgb8", "bgra8", "rgba8", "rgb16", "rgba16", "bgr16", "bgra16", "8UC2", "8UC3", "8UC4",
        "8SC1", "8SC2", "8SC3", "8SC4", "16UC1", "16UC2", "16UC3", "16UC4", "16SC1", "16SC3", "32SC1", "32SC4", "32FC1", "32FC2",
        "32FC3", "32FC4", "64FC1", "64FC4", "bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8", "bayer_rggb16",
        "bayer_bggr16", "bayer_gbrg16", "bayer_grbg16", "yuv422", "yuv422_yuy2", "uyvy", "yuyv", "nv21", "nv24", "jpeg", "png",
        "", " ", "MONO8", "Mono8", "mono8 ", " mono8", "mono8\n", "mono", "mono32", "bgr", "rgb", "8UC", "8UC0", "8UC5", "8UC9",
        "8UC1000", "16UC", "32FC", "64FC", "UC1", "8U", "bgr8; rm -rf /", "%s%s%n", std::string("mono8\0x", 7),
        std::string("\0", 1), std::string(4096, 'm'), "\xff\xfe", "mono8\xc3\xa9"};
    static const std::vector<std::string> kSupported = {"mono8", "8UC1", "mono16", "bgr8", "rgb8", "bgra8", "rgba8"};
    if (pick(0, 1) == 0) return kSupported[pick(0, kSupported.size() - 1)];  // so that the other checks are reached often
    if (pick(0, 9) == 0) {  // random bytes
      std::string s(pick(0, 40), ' ');
      for (char& c : s) c = static_cast<char>(pick(0, 255));
      return s;
    }
    return kEncodings[pick(0, kEncodings.size() - 1)];
  }

  double value() {
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    static const double kSpecial[] = {0.0, -0.0, 1.0, -1.0, 610.0, 1e300, -1e300, 1e-300, 5e-324, 1e9, -610.0};
    switch (pick(0, 5)) {
      case 0: return nan;
      case 1: return pick(0, 1) ? inf : -inf;
      case 2: return kSpecial[pick(0, sizeof(kSpecial) / sizeof(kSpecial[0]) - 1)];
      default: return std::uniform_real_distribution<double>(-2000, 2000)(rng_);
    }
  }

  sensor_msgs::CameraInfo cameraInfo() {
    sensor_msgs::CameraInfo c = info(camera());
    c.width = side();
    c.height = side();
    const int k = pick(0, 3);
    if (k == 0) {
      for (double& v : c.K) v = value();
    } else if (k == 1) {
      c.K[pick(0, 8)] = value();
    }
    static const std::vector<std::string> kModels = {"plumb_bob", "rational_polynomial", "", "equidistant", "fisheye", "PLUMB_BOB",
                                                     std::string("plumb_bob\0", 10), "plumb_bob ", std::string(10000, 'p')};
    c.distortion_model = kModels[pick(0, kModels.size() - 1)];
    c.D.resize(pick(0, 3) == 0 ? pick(0, 300) : pick(0, 14));
    for (double& d : c.D) d = pick(0, 2) ? 0.0 : value();
    return c;
  }

  sensor_msgs::ImagePtr image() {
    auto m = boost::make_shared<sensor_msgs::Image>();
    m->encoding = encoding();
    m->width = side();
    m->height = side();
    m->is_bigendian = pick(0, 1);
    const uint64_t bpp = std::max(1, modex::vision::bytesPerPixel(m->encoding));
    const uint64_t row = m->width * bpp;
    switch (pick(0, 6)) {
      case 0: m->step = 0; break;
      case 1: m->step = static_cast<uint32_t>(std::min<uint64_t>(row == 0 ? 0 : row - 1, 4294967295u)); break;
      case 2: m->step = 4294967295u; break;
      case 3: m->step = 1u << pick(0, 31); break;
      case 4: m->step = static_cast<uint32_t>(std::min<uint64_t>(row + pick(0, 3), 4294967295u)); break;
      default: m->step = static_cast<uint32_t>(std::min<uint64_t>(row, 4294967295u)); break;
    }
    const uint64_t need = static_cast<uint64_t>(m->step) * m->height;
    uint64_t bytes = pick(0, 2000);
    if (need <= (1u << 20)) {
      const int d = pick(0, 4);
      bytes = d == 0 ? need : d == 1 ? (need > 0 ? need - 1 : 0) : d == 2 ? need + 1 : d == 3 ? need / 2 : bytes;
    }
    m->data.resize(bytes);
    for (size_t i = 0; i < bytes; ++i) m->data[i] = i < 4096 ? static_cast<uint8_t>(pick(0, 255)) : static_cast<uint8_t>(i * 37);
    return m;
  }

  // A CameraInfo and an image that agree and are well formed, of a random
  // small size (many below the detector's minimum), random content.
  std::pair<sensor_msgs::CameraInfo, sensor_msgs::ImagePtr> consistentPair() {
    static const std::vector<std::string> kGood = {"mono8", "8UC1", "mono16", "bgr8", "rgb8", "bgra8", "rgba8"};
    const uint32_t w = pick(1, 48), h = pick(1, 48);
    sensor_msgs::CameraInfo c = info(CameraModel::pinhole(w, h, pick(1, 2000), pick(1, 2000), w / 2.0, h / 2.0));
    auto m = boost::make_shared<sensor_msgs::Image>();
    m->encoding = kGood[pick(0, kGood.size() - 1)];
    m->width = w;
    m->height = h;
    m->step = w * modex::vision::bytesPerPixel(m->encoding) + pick(0, 1) * 8;
    m->data.resize(static_cast<size_t>(m->step) * h);
    const int pattern = pick(0, 2);
    for (size_t i = 0; i < m->data.size(); ++i) {
      m->data[i] = pattern == 0 ? 128 : pattern == 1 ? static_cast<uint8_t>(pick(0, 255)) : ((i / 3) % 2) * 255;
    }
    return {c, m};
  }

  int pick(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }

 private:
  std::mt19937 rng_;
};

}  // namespace

// A few thousand generated images and CameraInfos (sizes 0..2^32-1, huge and
// short steps, short and long data, every encoding string, NaN and infinite
// intrinsics, D of any length, unknown distortion models, and well-formed
// small images of random content at and below the detector's minimum):
// both trackers (decimation 2 and 1.5) stay alive and still track afterwards.
TEST_F(TrackerIO, SurvivesThousandsOfGeneratedImagesAndCameraInfos) {
  const cv::Mat scene = sceneImage();
  expectTracking("start-up");
  ASSERT_TRUE(publishUntil([&] { return mono(scene); }, [&] { return d15_poses_ > 0; })) << "the decimation 1.5 tracker gives no pose";
  const long received0 = diagCount("images received"), infos0 = diagCount("CameraInfo refused");
  const long processed0 = diagCount("images processed");
  Generator gen(20);
  constexpr int kMessages = 4000;
  int images = 0, infos = 0;
  for (int i = 0; i < kMessages && ros::ok(); ++i) {
    const int kind = gen.pick(0, 9);
    if (kind < 2) {
      info_pub_.publish(gen.cameraInfo());
      ++infos;
    } else if (kind < 4) {
      image_pub_.publish(gen.image());
      ++images;
    } else if (kind < 7) {  // a valid CameraInfo, then a generated image
      info_pub_.publish(info(camera()));
      image_pub_.publish(gen.image());
      ++infos;
      ++images;
    } else {
      auto [c, m] = gen.consistentPair();
      info_pub_.publish(c);
      ros::WallDuration(0.0005).sleep();
      image_pub_.publish(m);
      ++infos;
      ++images;
    }
    ros::WallDuration(0.001).sleep();  // about the rate of a fast camera; the node's queues drop the rest
    if (i % 20 == 0) ros::spinOnce();
  }
  ROS_INFO("published %d generated images and %d CameraInfos", images, infos);
  expectTracking("thousands of generated images and CameraInfos");
  const int d15_before = d15_poses_;
  EXPECT_TRUE(publishUntil([&] { return mono(scene); }, [&] { return d15_poses_ > d15_before + 1; }))
      << "the decimation 1.5 tracker stopped tracking";
  ROS_INFO("tag_tracker received %ld of them; refused: encoding %ld, size %ld, step or data %ld, size differs %ld, "
           "no CameraInfo %ld, CameraInfo %ld (totals); %ld processed",
           diagCount("images received") - received0, diagCount("images refused: encoding"),
           diagCount("images refused: size out of range"), diagCount("images refused: step or data size"),
           diagCount("images refused: size differs from CameraInfo"), diagCount("images dropped: no CameraInfo"),
           diagCount("CameraInfo refused"), diagCount("images processed") - processed0);
  // the generated stream really reached the node, and every kind of refusal was seen
  EXPECT_GT(diagCount("images received") - received0, images / 4);
  EXPECT_GT(diagCount("CameraInfo refused") - infos0, infos / 8);
  for (const std::string key : {"images refused: encoding", "images refused: size out of range", "images refused: step or data size",
                                "images refused: size differs from CameraInfo", "images dropped: no CameraInfo"}) {
    EXPECT_GT(diagCount(key), 0) << key;
  }
  EXPECT_GT(diagCount("images processed") - processed0, 100);  // generated images that reached the detector
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_tag_tracker");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}

// tag_tracker_node: AprilTag poses and the paper's object state from a camera.
// All vision is in modex::vision::TagTracker; this node adapts topics to it.
//
// Subscribes  image (sensor_msgs/Image, any image_transport), camera_info
//             (sensor_msgs/CameraInfo; the latest valid one is used for each
//             image). Two plain subscriptions rather than a CameraSubscriber:
//             each topic remaps on its own, and a missing CameraInfo is reported
//             instead of images silently never arriving.
// Publishes   ~<name>/pose (geometry_msgs/PoseStamped), ~<name>/state
//             (modex/ObjectState) per configured tag and bundle, tf
//             camera frame -> <tf_prefix><name>, ~debug_image (only drawn while
//             someone subscribes), /diagnostics.
// Parameters  ~config (YAML path), ~camera_frame (override the image's
//             frame_id), ~publish_tf (true), ~tf_prefix (""),
//             ~decimation / ~threads (override the YAML's when set),
//             ~diagnostics_window (10 s: refusals within it make the status WARN),
//             ~yaw_reference_frame ("": the state's yaw is relative to the camera-facing
//             orientation; a frame such as "world": relative to that frame's axes, from
//             the static tf reference -> the image's frame (/tf_static: a camera's
//             mounting), for a camera at a slant, docs/vision.md; until that tf is
//             known each image is dropped and counted).
//             A parameter of the wrong type stops the node at start with its name.
// Every image is checked whole (vision::checkImage: encoding, size limits,
// step, data size, the CameraInfo's size) before any byte of it is read;
// nothing else reaches the detector.
#include <cv_bridge/cv_bridge.h>
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/PoseStamped.h>
#include <image_transport/image_transport.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <type_traits>

#include "modex/ObjectState.h"
#include "modex/core/error.h"
#include "modex/vision/tracker.h"

namespace modex {

class TagTrackerNode {
 public:
  TagTrackerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : it_(nh), pit_(pnh), updater_(nh, pnh), config_(loadConfig(pnh)), tracker_(config_) {
    const double window = param(pnh, "diagnostics_window", 10.0, "a number of seconds");
    try {
      recent_images_ = vision::RecentRefusals(window);
      recent_infos_ = vision::RecentRefusals(window);
    } catch (const Error& e) {
      throw Error(std::string("~diagnostics_window: ") + e.what());
    }
    camera_frame_ = param<std::string>(pnh, "camera_frame", "", "a string");
    publish_tf_ = param(pnh, "publish_tf", true, "true or false");
    tf_prefix_ = param<std::string>(pnh, "tf_prefix", "", "a string");
    yaw_reference_frame_ = param<std::string>(pnh, "yaw_reference_frame", "", "a string");
    if (!yaw_reference_frame_.empty()) {
      // the camera's mounting from /tf_static only (latched; a moved camera re-sends it): a
      // listener on /tf as well would take in this node's own object frames, whose
      // lockstep stamps restart with a simulated episode, and warn on every one
      tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
      tf_static_sub_ = nh.subscribe<tf2_msgs::TFMessage>(
          "/tf_static", 10, boost::function<void(const tf2_msgs::TFMessage::ConstPtr&)>([this](const auto& m) {
            for (const auto& t : m->transforms) tf_buffer_->setTransform(t, "tf_static", true);
          }));
    }
    for (const auto& name : tracker_.names()) {
      Outputs& o = outputs_[name];
      o.pose = pnh.advertise<geometry_msgs::PoseStamped>(name + "/pose", 10);
      o.state = pnh.advertise<modex::ObjectState>(name + "/state", 10);
    }
    debug_pub_ = pit_.advertise("debug_image", 1);
    info_sub_ = nh.subscribe("camera_info", 5, &TagTrackerNode::onInfo, this);
    image_sub_ = it_.subscribe("image", 2, &TagTrackerNode::onImage, this, image_transport::TransportHints("raw", {}, pnh));
    updater_.setHardwareID("tag_tracker");
    updater_.add("tag tracker", this, &TagTrackerNode::diagnose);
    // one spinner thread runs every callback, so the counters need no lock
    // update() publishes once per ~diagnostic_period (1 s by default); polled often so that a shorter period holds
    diag_timer_ = nh.createTimer(ros::Duration(0.1), [this](const ros::TimerEvent&) { updater_.update(); });
    std::string names;
    for (const auto& n : tracker_.names()) names += (names.empty() ? "" : ", ") + n;
    ROS_INFO("tag_tracker_node: family %s, decimation %.1f, %d thread(s), tracking %s; image on %s, camera_info on %s",
             config_.detector.family.c_str(), config_.detector.decimation, config_.detector.threads, names.c_str(),
             image_sub_.getTopic().c_str(), info_sub_.getTopic().c_str());
  }

 private:
  struct Outputs {
    ros::Publisher pose, state;
    modex::ObjectState last;
  };

  // A parameter of the wrong type is an error at start, not silently the default.
  template <typename T>
  static T param(ros::NodeHandle& pnh, const std::string& name, T fallback, const char* expected) {
    if (!pnh.hasParam(name)) return fallback;
    if constexpr (std::is_same_v<T, int>) {  // roscpp would round a double to an int
      XmlRpc::XmlRpcValue x;
      if (!pnh.getParam(name, x) || x.getType() != XmlRpc::XmlRpcValue::TypeInt) throw Error("~" + name + " must be " + expected);
      return static_cast<int>(x);
    } else {
      T v;
      if (!pnh.getParam(name, v)) throw Error("~" + name + " must be " + expected);
      return v;
    }
  }

  static vision::TrackerConfig loadConfig(ros::NodeHandle& pnh) {
    std::string path = param<std::string>(pnh, "config", "", "a file path");
    if (path.empty()) path = std::string(MODEX_SOURCE_DIR) + "/config/tags/objects.yaml";
    vision::TrackerConfig c = vision::loadTrackerConfig(path);  // throws with the file and field
    c.detector.decimation = param(pnh, "decimation", c.detector.decimation, "a number >= 1");
    c.detector.threads = param(pnh, "threads", c.detector.threads, "an integer");
    vision::validate(c);
    return c;
  }

  static double now() { return ros::WallTime::now().toSec(); }  // the window runs on wall time, whatever the stamps say

  void onInfo(const sensor_msgs::CameraInfo::ConstPtr& msg) {
    vision::CameraModel cam;
    // sizes above INT_MAX are refused as too large, not wrapped to negative
    cam.width = static_cast<int>(std::min<std::uint32_t>(msg->width, std::numeric_limits<int>::max()));
    cam.height = static_cast<int>(std::min<std::uint32_t>(msg->height, std::numeric_limits<int>::max()));
    for (int i = 0; i < 9; ++i) cam.K.val[i] = msg->K[i];
    cam.D = msg->D;
    const std::string why = vision::cameraInfoProblem(cam, msg->distortion_model, config_.detector.decimation);
    if (!why.empty()) {
      ++bad_info_;
      camera_valid_ = false;
      last_info_refusal_ = "CameraInfo refused: " + why;
      recent_infos_.refused(now(), last_info_refusal_);
      ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: CameraInfo on %s refused: %s [%lu refused so far]",
                         info_sub_.getTopic().c_str(), why.c_str(), bad_info_);
      return;
    }
    recent_infos_.accepted(now());
    camera_ = cam;
    camera_valid_ = true;
  }

  void refuse(unsigned long& counter, const std::string& why) {
    ++counter;
    last_image_refusal_ = why;
    recent_images_.refused(now(), why);
    ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: image on %s refused: %s [%lu refused for this reason so far]",
                       image_sub_.getTopic().c_str(), why.c_str(), counter);
  }

  void onImage(const sensor_msgs::Image::ConstPtr& msg) {
    ++images_;
    if (!camera_valid_) {
      refuse(no_info_, "no valid CameraInfo on " + info_sub_.getTopic() + (bad_info_ ? " (the latest was refused)" : " yet"));
      return;
    }
    vision::ImageLayout layout;
    layout.encoding = msg->encoding;
    layout.width = msg->width;
    layout.height = msg->height;
    layout.step = msg->step;
    layout.data_size = msg->data.size();
    const vision::ImageCheck check = vision::checkImage(layout, config_.detector.decimation, camera_);
    switch (check.fault) {
      case vision::ImageFault::none: break;
      case vision::ImageFault::encoding: refuse(bad_encoding_, check.reason); return;
      case vision::ImageFault::size: refuse(bad_size_, check.reason); return;
      case vision::ImageFault::layout: refuse(bad_layout_, check.reason); return;
      case vision::ImageFault::camera_mismatch: refuse(mismatch_, check.reason); return;
    }
    const std::string frame = camera_frame_.empty() ? msg->header.frame_id : camera_frame_;
    if (!yaw_reference_frame_.empty()) {
      // the camera's orientation in the reference frame, the latest known (a camera can be moved)
      try {
        const auto t = tf_buffer_->lookupTransform(yaw_reference_frame_, frame, ros::Time(0));
        const auto& q = t.transform.rotation;  // reference_R_camera
        tracker_.setYawReference(Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized().toRotationMatrix().transpose());
      } catch (const std::exception& e) {  // tf2::TransformException, or not a rotation
        refuse(no_reference_, "no yaw reference: tf " + yaw_reference_frame_ + " -> " + frame + ": " + e.what());
        return;
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat grey;
    cv_bridge::CvImageConstPtr cv_image;
    try {
      cv_image = cv_bridge::toCvShare(msg);
      grey = vision::toGrey(cv_image->image, msg->encoding);
    } catch (const std::exception& e) {  // not expected after checkImage; kept so that nothing escapes
      refuse(bad_layout_, std::string("conversion failed: ") + e.what());
      return;
    }
    vision::FrameResult r;
    try {
      r = tracker_.process(grey, camera_);
    } catch (const std::exception& e) {  // modex::Error, or OpenCV on a degenerate input
      refuse(failed_, std::string("tracker error: ") + e.what());
      return;
    }
    ++processed_;
    recent_images_.accepted(now());
    duplicates_ += r.duplicates;
    if (!r.unknown_ids.empty()) {
      std::string ids;
      for (int id : r.unknown_ids) ids += (ids.empty() ? "" : ", ") + std::to_string(id);
      ROS_WARN_THROTTLE(10.0, "tag_tracker_node: ignoring tag id(s) %s: not in the config (%lu unknown sightings so far)",
                        ids.c_str(), static_cast<unsigned long>(tracker_.unknownTotal()));
    }
    std::map<std::string, const vision::TrackedPose*> seen;
    for (const auto& p : r.poses) seen[p.name] = &p;
    std::vector<geometry_msgs::TransformStamped> tfs;
    for (auto& [name, out] : outputs_) {
      out.last.header.stamp = msg->header.stamp;
      out.last.header.frame_id = frame;
      out.last.name = name;
      auto it = seen.find(name);
      out.last.visible = it != seen.end();
      if (it != seen.end()) {
        const auto& p = *it->second;
        out.last.u = p.state.u;
        out.last.v = p.state.v;
        out.last.yaw = p.state.yaw;
        geometry_msgs::PoseStamped ps;
        ps.header = out.last.header;
        const Eigen::Quaterniond q(p.camera_T_object.linear());
        ps.pose.position.x = p.camera_T_object.translation().x();
        ps.pose.position.y = p.camera_T_object.translation().y();
        ps.pose.position.z = p.camera_T_object.translation().z();
        ps.pose.orientation.w = q.w();
        ps.pose.orientation.x = q.x();
        ps.pose.orientation.y = q.y();
        ps.pose.orientation.z = q.z();
        out.pose.publish(ps);
        geometry_msgs::TransformStamped t;
        t.header = ps.header;
        t.child_frame_id = tf_prefix_ + name;
        t.transform.translation.x = ps.pose.position.x;
        t.transform.translation.y = ps.pose.position.y;
        t.transform.translation.z = ps.pose.position.z;
        t.transform.rotation = ps.pose.orientation;
        tfs.push_back(t);
      }
      out.state.publish(out.last);
    }
    if (publish_tf_ && !tfs.empty()) tf_.sendTransform(tfs);
    if (debug_pub_.getNumSubscribers() > 0) {  // drawing costs: only for a viewer
      try {
        cv::Mat bgr;
        cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
        vision::drawResult(bgr, r, camera_, config_);
        debug_pub_.publish(cv_bridge::CvImage(msg->header, sensor_msgs::image_encodings::BGR8, bgr).toImageMsg());
      } catch (const std::exception& e) {
        ROS_WARN_THROTTLE(5.0, "tag_tracker_node: debug image not drawn: %s", e.what());
      }
    }
    last_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& s) {
    using diagnostic_msgs::DiagnosticStatus;
    const double t = now();
    const auto img = recent_images_.recent(t), info = recent_infos_.recent(t);
    char window[32];
    std::snprintf(window, sizeof window, "%.9g s", recent_images_.window());
    if (!camera_valid_) {
      s.summary(DiagnosticStatus::ERROR, bad_info_ ? "no valid CameraInfo: " + last_info_refusal_
                                                   : "no CameraInfo received on " + info_sub_.getTopic() + " yet");
    } else if (img.refused > 0) {
      s.summary(DiagnosticStatus::WARN, std::to_string(img.refused) + " of " + std::to_string(img.refused + img.accepted) +
                                            " images refused in the last " + window + "; latest: " + img.last_reason);
    } else if (info.refused > 0) {
      s.summary(DiagnosticStatus::WARN, std::to_string(info.refused) + " CameraInfo refused in the last " + window +
                                            "; latest: " + info.last_reason);
    } else if (img.accepted == 0) {
      s.summary(DiagnosticStatus::WARN, "no image in the last " + std::string(window) + " on " + image_sub_.getTopic());
    } else {
      s.summary(DiagnosticStatus::OK, "tracking: " + std::to_string(img.accepted) + " images in the last " + window +
                                          ", none refused");
    }
    s.add("window", window);
    s.add("recent images processed", img.accepted);
    s.add("recent images refused", img.refused);
    s.add("recent CameraInfo refused", info.refused);
    s.add("latest image refusal", last_image_refusal_.empty() ? "none" : last_image_refusal_);
    s.add("latest CameraInfo refusal", last_info_refusal_.empty() ? "none" : last_info_refusal_);
    // totals since start-up
    s.add("images received", images_);
    s.add("images processed", processed_);
    s.add("images refused: encoding", bad_encoding_);
    s.add("images refused: size out of range", bad_size_);
    s.add("images refused: step or data size", bad_layout_);
    s.add("images refused: size differs from CameraInfo", mismatch_);
    s.add("images dropped: no CameraInfo", no_info_);
    s.add("images dropped: no yaw reference tf", no_reference_);
    s.add("yaw reference", yaw_reference_frame_.empty() ? "facing the camera" : yaw_reference_frame_);
    s.add("CameraInfo refused", bad_info_);
    s.add("frames skipped: tracker error", failed_);
    s.add("unknown tag sightings", static_cast<unsigned long>(tracker_.unknownTotal()));
    s.add("duplicate tag sightings", duplicates_);
    std::string ids;
    for (const auto& [id, n] : tracker_.unknownCounts()) ids += (ids.empty() ? "" : ", ") + std::to_string(id) + " x" + std::to_string(n);
    s.add("unknown tag ids", ids.empty() ? "none" : ids);
    s.add("last frame ms", last_ms_);
  }

  image_transport::ImageTransport it_, pit_;
  diagnostic_updater::Updater updater_;
  vision::TrackerConfig config_;
  vision::TagTracker tracker_;
  std::string camera_frame_, tf_prefix_, yaw_reference_frame_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;  // only with ~yaw_reference_frame
  ros::Subscriber tf_static_sub_;
  bool publish_tf_ = true;
  std::map<std::string, Outputs> outputs_;
  image_transport::Publisher debug_pub_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber info_sub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::Timer diag_timer_;
  vision::CameraModel camera_;
  bool camera_valid_ = false;
  vision::RecentRefusals recent_images_, recent_infos_;
  std::string last_image_refusal_, last_info_refusal_;
  unsigned long images_ = 0, processed_ = 0, bad_encoding_ = 0, bad_size_ = 0, bad_layout_ = 0, mismatch_ = 0, no_info_ = 0,
                bad_info_ = 0, failed_ = 0, duplicates_ = 0, no_reference_ = 0;
  double last_ms_ = 0.0;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "tag_tracker");
  ros::NodeHandle nh, pnh("~");
  try {
    modex::TagTrackerNode node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("tag_tracker_node: %s", e.what());
    return 1;
  }
  return 0;
}

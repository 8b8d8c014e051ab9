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
//             ~decimation / ~threads (override the YAML's when set).
#include <cv_bridge/cv_bridge.h>
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/PoseStamped.h>
#include <image_transport/image_transport.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_ros/transform_broadcaster.h>

#include <chrono>
#include <map>

#include "modex/ObjectState.h"
#include "modex/core/error.h"
#include "modex/vision/tracker.h"

namespace modex {

class TagTrackerNode {
 public:
  TagTrackerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : it_(nh), pit_(pnh), updater_(nh, pnh), config_(loadConfig(pnh)), tracker_(config_) {
    camera_frame_ = pnh.param<std::string>("camera_frame", "");
    publish_tf_ = pnh.param("publish_tf", true);
    tf_prefix_ = pnh.param<std::string>("tf_prefix", "");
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
    diag_timer_ = nh.createTimer(ros::Duration(0.5), [this](const ros::TimerEvent&) { updater_.update(); });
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

  static vision::TrackerConfig loadConfig(ros::NodeHandle& pnh) {
    std::string path = pnh.param<std::string>("config", "");
    if (path.empty()) path = std::string(MODEX_SOURCE_DIR) + "/config/tags/objects.yaml";
    vision::TrackerConfig c = vision::loadTrackerConfig(path);  // throws with the file and field
    double decimation;
    if (pnh.getParam("decimation", decimation)) c.detector.decimation = decimation;
    int threads;
    if (pnh.getParam("threads", threads)) c.detector.threads = threads;
    vision::validate(c);
    return c;
  }

  void onInfo(const sensor_msgs::CameraInfo::ConstPtr& msg) {
    vision::CameraModel cam;
    cam.width = static_cast<int>(msg->width);
    cam.height = static_cast<int>(msg->height);
    for (int i = 0; i < 9; ++i) cam.K.val[i] = msg->K[i];
    cam.D = msg->D;
    std::string why;
    if (msg->distortion_model != "plumb_bob" && msg->distortion_model != "rational_polynomial" &&
        !(msg->distortion_model.empty() && msg->D.empty())) {
      why = "distortion_model '" + msg->distortion_model + "' (expected plumb_bob or rational_polynomial)";
    } else {
      try {
        cam.validate();
      } catch (const Error& e) {
        why = e.what();
      }
    }
    if (!why.empty()) {
      ++bad_info_;
      camera_valid_ = false;
      ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: CameraInfo on %s refused: %s [%lu refused so far]",
                         info_sub_.getTopic().c_str(), why.c_str(), bad_info_);
      return;
    }
    camera_ = cam;
    camera_valid_ = true;
  }

  void onImage(const sensor_msgs::Image::ConstPtr& msg) {
    ++images_;
    if (!camera_valid_) {
      ++no_info_;
      ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: image dropped: no valid CameraInfo on %s yet [%lu dropped so far]",
                         info_sub_.getTopic().c_str(), no_info_);
      return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat grey;
    cv_bridge::CvImageConstPtr cv_image;
    try {
      // checked first: cv_bridge's own error for an encoding it does not know is less clear
      if (!vision::isSupportedEncoding(msg->encoding)) vision::toGrey(cv::Mat(), msg->encoding);
      cv_image = cv_bridge::toCvShare(msg);
      grey = vision::toGrey(cv_image->image, msg->encoding);
    } catch (const std::exception& e) {  // modex::Error, cv_bridge::Exception (bad step or size)
      ++bad_encoding_;
      ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: image on %s refused: %s [%lu refused so far]",
                         image_sub_.getTopic().c_str(), e.what(), bad_encoding_);
      return;
    }
    vision::FrameResult r;
    try {
      r = tracker_.process(grey, camera_);
    } catch (const std::exception& e) {  // modex::Error (image vs camera), or OpenCV on a degenerate input
      ++failed_;
      ROS_ERROR_THROTTLE(5.0, "tag_tracker_node: frame skipped: %s [%lu skipped so far]", e.what(), failed_);
      return;
    }
    ++processed_;
    duplicates_ += r.duplicates;
    if (!r.unknown_ids.empty()) {
      std::string ids;
      for (int id : r.unknown_ids) ids += (ids.empty() ? "" : ", ") + std::to_string(id);
      ROS_WARN_THROTTLE(10.0, "tag_tracker_node: ignoring tag id(s) %s: not in the config (%lu unknown sightings so far)",
                        ids.c_str(), static_cast<unsigned long>(tracker_.unknownTotal()));
    }
    const std::string frame = camera_frame_.empty() ? msg->header.frame_id : camera_frame_;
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
    if (!camera_valid_) {
      s.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "no valid CameraInfo");
    } else if (bad_encoding_ + failed_ > 0) {
      s.summary(diagnostic_msgs::DiagnosticStatus::WARN, "some images refused (see counts)");
    } else {
      s.summary(diagnostic_msgs::DiagnosticStatus::OK, "tracking");
    }
    s.add("images received", images_);
    s.add("images processed", processed_);
    s.add("images refused: encoding or data", bad_encoding_);
    s.add("images dropped: no CameraInfo", no_info_);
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
  std::string camera_frame_, tf_prefix_;
  bool publish_tf_ = true;
  std::map<std::string, Outputs> outputs_;
  image_transport::Publisher debug_pub_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber info_sub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::Timer diag_timer_;
  vision::CameraModel camera_;
  bool camera_valid_ = false;
  unsigned long images_ = 0, processed_ = 0, bad_encoding_ = 0, no_info_ = 0, bad_info_ = 0, failed_ = 0, duplicates_ = 0;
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

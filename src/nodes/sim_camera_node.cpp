// sim_camera_node: a simulated RealSense-D415-like colour camera over the
// XHAND object scenes, rendered headless with MuJoCo 2.2's renderer on an EGL
// surfaceless context (Mesa's llvmpipe where there is no GPU). All rendering is
// in modex::render; this node adapts topics to it.
//
// A separate node, not a camera inside sim_hand_node: rendering in software
// takes tens of milliseconds a frame and would stall the simulator's real-time
// loop, and a node of its own is what a real camera driver replaces.
//
// Subscribes  joint_states (sensor_msgs/JointState, the hand's joints by name)
//             and object_truth (geometry_msgs/PoseStamped, world frame) from
//             sim_hand_node: the world the camera photographs. ~set_pose
//             (geometry_msgs/Pose: the optical frame in the world) moves the camera.
// Publishes   image (sensor_msgs/Image, mono8 or rgb8) and camera_info
//             (sensor_msgs/CameraInfo, plumb_bob with zero distortion), at
//             ~rate Hz once both inputs have arrived; stamped with the older
//             of the two inputs' stamps (the state it shows, whole). Only images: no pose, no id, nothing the scene knows.
//             A static tf world -> ~frame_id places the camera.
// Parameters  ~scene (cube | orange | cylinder), ~rate (30), ~width (640),
//             ~height (480), ~fx ~fy ~cx ~cy (a D415's colour stream),
//             ~position [x y z], ~look_at [x y z], ~up [x y z] (world; default
//             0.40 m above the palm looking down), ~encoding (mono8 | rgb8),
//             ~noise_sigma (grey levels), ~blur_sigma (pixels), ~seed,
//             ~antialias_samples (0; 4 smooths edges at 3.5x the frame time),
//             ~frame_id (camera_color_optical_frame), ~world_frame (world).
#include <geometry_msgs/Pose.h>
#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <chrono>
#include <cstring>
#include <map>

#include "modex/core/error.h"
#include "modex/core/object_scene.h"
#include "modex/render/scene_camera.h"

namespace modex {

class SimCameraNode {
 public:
  SimCameraNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
    const std::string root = pnh.param<std::string>("package_root", defaultPackageRoot());
    const std::string scene = pnh.param<std::string>("scene", "cube");
    ObjectScene checked(scene, root);  // unknown scene: the error lists the known ones; checks the model
    model_ = mj_copyModel(nullptr, checked.mj());
    data_ = mj_makeData(model_);
    mj_copyData(data_, model_, checked.mjdata());
    object_qpos_ = -1;
    for (int j = 0; j < model_->njnt; ++j) {
      if (model_->jnt_type[j] == mjJNT_FREE) {
        object_qpos_ = model_->jnt_qposadr[j];
      } else {
        joint_qpos_[mj_id2name(model_, mjOBJ_JOINT, j)] = model_->jnt_qposadr[j];
      }
    }

    render::Intrinsics k;
    k.width = pnh.param("width", k.width);
    k.height = pnh.param("height", k.height);
    k.fx = pnh.param("fx", k.fx);
    k.fy = pnh.param("fy", k.fy);
    k.cx = pnh.param("cx", k.cx);
    k.cy = pnh.param("cy", k.cy);
    render::Effects fx;
    fx.noise_sigma = pnh.param("noise_sigma", fx.noise_sigma);
    fx.blur_sigma = pnh.param("blur_sigma", fx.blur_sigma);
    fx.seed = static_cast<std::uint64_t>(pnh.param("seed", 1));
    fx.antialias_samples = pnh.param("antialias_samples", fx.antialias_samples);
    encoding_ = pnh.param<std::string>("encoding", "mono8");
    if (encoding_ != "mono8" && encoding_ != "rgb8") {
      throw Error("parameter ~encoding is '" + encoding_ + "' (expected mono8 or rgb8)");
    }
    rate_ = pnh.param("rate", 30.0);
    if (!(rate_ > 0 && rate_ <= 240)) throw Error("parameter ~rate must be in (0, 240] Hz");
    frame_id_ = pnh.param<std::string>("frame_id", "camera_color_optical_frame");
    world_frame_ = pnh.param<std::string>("world_frame", "world");
    render::Placement place;
    place.eye = vec3(pnh, "position", place.eye);
    place.target = vec3(pnh, "look_at", place.target);
    place.up = vec3(pnh, "up", place.up);

    gl_ = std::make_unique<render::GlContext>();  // no EGL/GL: the error says which call and which packages
    camera_ = std::make_unique<render::SceneCamera>(model_, k, fx);  // bad intrinsics/effects: says which
    setPose(place.pose());
    fillInfo(k);

    image_pub_ = nh.advertise<sensor_msgs::Image>("image", 2);
    info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("camera_info", 2);
    joints_sub_ = nh.subscribe("joint_states", 5, &SimCameraNode::onJoints, this);
    truth_sub_ = nh.subscribe("object_truth", 5, &SimCameraNode::onTruth, this);
    pose_sub_ = pnh.subscribe("set_pose", 2, &SimCameraNode::onSetPose, this);
    timer_ = nh.createWallTimer(ros::WallDuration(1.0 / rate_), &SimCameraNode::onTimer, this);
    ROS_INFO("sim_camera_node: %s on %s, %dx%d %s at %.0f Hz, f %.1f px, camera at (%.3f, %.3f, %.3f)", scene.c_str(),
             gl_->renderer().c_str(), k.width, k.height, encoding_.c_str(), rate_, k.fx, place.eye.x(), place.eye.y(),
             place.eye.z());
  }

  ~SimCameraNode() {
    camera_.reset();  // its GL objects go while the context is still there
    gl_.reset();
    if (data_) mj_deleteData(data_);
    if (model_) mj_deleteModel(model_);
  }

 private:
  static Eigen::Vector3d vec3(ros::NodeHandle& pnh, const std::string& name, const Eigen::Vector3d& fallback) {
    std::vector<double> v;
    if (!pnh.getParam(name, v)) {
      if (pnh.hasParam(name)) throw Error("parameter ~" + name + " must be a list of 3 numbers");
      return fallback;
    }
    if (v.size() != 3 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      throw Error("parameter ~" + name + " must be 3 finite numbers, got " + std::to_string(v.size()) + " values");
    }
    return {v[0], v[1], v[2]};
  }

  void setPose(const Eigen::Isometry3d& T) {
    camera_->setPose(T);
    geometry_msgs::TransformStamped t;
    t.header.stamp = ros::Time::now();
    t.header.frame_id = world_frame_;
    t.child_frame_id = frame_id_;
    t.transform.translation.x = T.translation().x();
    t.transform.translation.y = T.translation().y();
    t.transform.translation.z = T.translation().z();
    const Eigen::Quaterniond q(T.linear());
    t.transform.rotation.w = q.w();
    t.transform.rotation.x = q.x();
    t.transform.rotation.y = q.y();
    t.transform.rotation.z = q.z();
    static_tf_.sendTransform(t);
  }

  void fillInfo(const render::Intrinsics& k) {
    info_.width = k.width;
    info_.height = k.height;
    info_.distortion_model = "plumb_bob";
    info_.D.assign(5, 0.0);  // MuJoCo renders an ideal pinhole
    info_.K = {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1};
    info_.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    info_.P = {k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0};
    info_.header.frame_id = frame_id_;
  }

  void onJoints(const sensor_msgs::JointState::ConstPtr& msg) {
    if (msg->name.size() != msg->position.size()) {
      ROS_WARN_THROTTLE(5.0, "sim_camera_node: joint_states with %zu names and %zu positions ignored", msg->name.size(),
                        msg->position.size());
      return;
    }
    for (size_t i = 0; i < msg->name.size(); ++i) {
      const auto it = joint_qpos_.find(msg->name[i]);
      if (it != joint_qpos_.end() && std::isfinite(msg->position[i])) data_->qpos[it->second] = msg->position[i];
    }
    have_joints_ = true;
    joints_stamp_ = std::max(joints_stamp_, msg->header.stamp);
  }

  void onTruth(const geometry_msgs::PoseStamped::ConstPtr& msg) {
    const auto& p = msg->pose;
    const double v[7] = {p.position.x, p.position.y, p.position.z, p.orientation.w, p.orientation.x, p.orientation.y,
                         p.orientation.z};
    for (double x : v) {
      if (!std::isfinite(x)) return;
    }
    std::memcpy(data_->qpos + object_qpos_, v, sizeof(v));
    have_object_ = true;
    truth_stamp_ = std::max(truth_stamp_, msg->header.stamp);
  }

  void onSetPose(const geometry_msgs::Pose::ConstPtr& msg) {
    const auto& o = msg->orientation;
    const Eigen::Quaterniond q(o.w, o.x, o.y, o.z);
    if (!(std::abs(q.norm() - 1.0) < 1e-3) || !std::isfinite(msg->position.x + msg->position.y + msg->position.z)) {
      ROS_WARN("sim_camera_node: set_pose refused (not a finite pose with a unit quaternion); the camera stays");
      return;
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(msg->position.x, msg->position.y, msg->position.z);
    setPose(T);
  }

  void onTimer(const ros::WallTimerEvent&) {
    if (!have_joints_ || !have_object_) {
      ROS_WARN_THROTTLE(5.0, "sim_camera_node: no image yet: waiting for %s%s%s", have_joints_ ? "" : "joint_states",
                        !have_joints_ && !have_object_ ? " and " : "", have_object_ ? "" : "object_truth");
      return;
    }
    mj_forward(model_, data_);
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat im = encoding_ == "mono8" ? camera_->renderGrey(data_) : camera_->renderRgb(data_);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (ms > 1000.0 / rate_) {
      ROS_WARN_THROTTLE(30.0, "sim_camera_node: a frame took %.0f ms to render, more than the %.0f Hz period", ms, rate_);
    }
    sensor_msgs::Image msg;
    // the older of the two inputs: a frame rendered between a step's joint_states and its
    // object_truth shows the new joints with the old object, and must not pass for the new
    // scene (in lockstep the planner takes the first image stamped at or after its step)
    const ros::Time stamp = std::min(joints_stamp_, truth_stamp_);
    msg.header.stamp = stamp.isZero() ? ros::Time::now() : stamp;
    msg.header.frame_id = frame_id_;
    msg.width = im.cols;
    msg.height = im.rows;
    msg.encoding = encoding_;
    msg.step = static_cast<std::uint32_t>(im.cols * im.elemSize());
    msg.data.assign(im.data, im.data + im.total() * im.elemSize());
    info_.header.stamp = msg.header.stamp;
    info_pub_.publish(info_);
    image_pub_.publish(msg);
  }

  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
  std::map<std::string, int> joint_qpos_;
  int object_qpos_ = -1;
  std::unique_ptr<render::GlContext> gl_;
  std::unique_ptr<render::SceneCamera> camera_;
  std::string encoding_, frame_id_, world_frame_;
  double rate_ = 30.0;
  bool have_joints_ = false, have_object_ = false;
  ros::Time joints_stamp_, truth_stamp_;  // the newest of each input
  sensor_msgs::CameraInfo info_;
  ros::Publisher image_pub_, info_pub_;
  ros::Subscriber joints_sub_, truth_sub_, pose_sub_;
  ros::WallTimer timer_;
  tf2_ros::StaticTransformBroadcaster static_tf_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_camera");
  ros::NodeHandle nh, pnh("~");
  try {
    modex::SimCameraNode node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("sim_camera_node: %s", e.what());
    return 1;
  }
  return 0;
}

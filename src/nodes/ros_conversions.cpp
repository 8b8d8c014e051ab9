#include "modex/ros/conversions.h"

namespace modex::ros_bridge {

void fillHandState(const HandDescription& hand, const std::vector<std::string>& joint_names,
                   const HandSnapshot& s, const ros::Time& stamp, modex::HandState* msg) {
  msg->header.stamp = stamp;
  msg->header.frame_id = hand.hand_frame;
  msg->hand = hand.name;
  const size_t fingers = static_cast<size_t>(s.fingertips.size() / 3);
  msg->fingertips.resize(fingers);
  for (size_t k = 0; k < fingers; ++k) {
    msg->fingertips[k].x = s.fingertips[3 * k];
    msg->fingertips[k].y = s.fingertips[3 * k + 1];
    msg->fingertips[k].z = s.fingertips[3 * k + 2];
  }
  msg->joint_names = joint_names;
  msg->joint_positions.assign(s.joint_positions.data(), s.joint_positions.data() + s.joint_positions.size());
  msg->action.assign(s.action.data(), s.action.data() + s.action.size());
}

void fillJointState(const std::vector<std::string>& joint_names, const HandSnapshot& s, const ros::Time& stamp,
                    sensor_msgs::JointState* msg) {
  msg->header.stamp = stamp;
  msg->name = joint_names;
  msg->position.assign(s.joint_positions.data(), s.joint_positions.data() + s.joint_positions.size());
  msg->velocity.assign(s.joint_velocities.data(), s.joint_velocities.data() + s.joint_velocities.size());
}

void fillHandInfo(const HandDescription& hand, const std::vector<std::string>& joint_names, double timestep,
                  modex::GetHandInfo::Response* info) {
  info->name = hand.name;
  info->description = hand.description;
  info->hand_frame = hand.hand_frame;
  info->state_dim = hand.state_dim;
  info->action_dim = hand.action_dim;
  info->joint_dim = hand.joint_dim;
  info->actuator_names = hand.actuators;
  info->joint_names = joint_names;
  info->fingertip_names = hand.fingertips;
  info->finger_labels = hand.finger_labels;
  info->skip_frames_quasi_static = hand.skip_frames_quasi_static;
  info->skip_frames_sequential = hand.skip_frames_sequential;
  info->success_threshold_m = hand.success_threshold_m;
  info->timestep = timestep;
  info->yaml = hand.yaml_text;
}

Eigen::VectorXd fingertipVector(const modex::HandState& msg) {
  Eigen::VectorXd v(3 * msg.fingertips.size());
  for (size_t k = 0; k < msg.fingertips.size(); ++k) {
    v[3 * k] = msg.fingertips[k].x;
    v[3 * k + 1] = msg.fingertips[k].y;
    v[3 * k + 2] = msg.fingertips[k].z;
  }
  return v;
}

geometry_msgs::TransformStamped fingertipsCenterTransform(const std::string& hand_frame, const Eigen::VectorXd& tips,
                                                         const ros::Time& stamp) {
  const Eigen::Vector3d mean = Eigen::Map<const Eigen::Matrix3Xd>(tips.data(), 3, tips.size() / 3).rowwise().mean();
  geometry_msgs::TransformStamped center;
  center.header.stamp = stamp;
  center.header.frame_id = hand_frame;
  center.child_frame_id = "fingertips_center";
  center.transform.translation.x = mean.x();
  center.transform.translation.y = mean.y();
  center.transform.translation.z = mean.z();
  center.transform.rotation.w = 1.0;
  return center;
}

}  // namespace modex::ros_bridge

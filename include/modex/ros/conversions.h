// Between the core's types and the ROS messages of the hand interface.
// Shared by every node that speaks that interface (sim hand, XHAND bridge).
#pragma once
#include <ros/time.h>
#include <geometry_msgs/TransformStamped.h>
#include <sensor_msgs/JointState.h>

#include <Eigen/Core>
#include <vector>

#include "modex/GetHandInfo.h"
#include "modex/HandState.h"
#include "modex/core/sim_hand.h"

namespace modex::ros_bridge {

void fillHandState(const HandDescription& hand, const std::vector<std::string>& joint_names,
                   const HandSnapshot& snapshot, const ros::Time& stamp, modex::HandState* msg);
void fillJointState(const std::vector<std::string>& joint_names, const HandSnapshot& snapshot,
                    const ros::Time& stamp, sensor_msgs::JointState* msg);
void fillHandInfo(const HandDescription& hand, const std::vector<std::string>& joint_names, double timestep,
                  modex::GetHandInfo::Response* info);

// The flattened internal-model state (3 values per fingertip) of a HandState.
Eigen::VectorXd fingertipVector(const modex::HandState& msg);

// The static "fingertips_center" frame under the hand frame: the mean of the given
// fingertips (x, y, z per tip), a view target for rviz that suits every hand.
geometry_msgs::TransformStamped fingertipsCenterTransform(const std::string& hand_frame, const Eigen::VectorXd& tips,
                                                         const ros::Time& stamp);

inline Eigen::VectorXd toEigen(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

}  // namespace modex::ros_bridge

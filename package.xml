<?xml version="1.0"?>
<package format="2">
  <name>modex</name>
  <version>0.1.0</version>
  <description>
    MoDex ROS: learned internal models (forward and inverse) of dexterous hands,
    bidirectional planning with them, MuJoCo simulated hands and a real XHAND bridge.
  </description>
  <maintainer email="modex-dev@example.com">MoDex ROS developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2_ros</depend>
  <depend>rosbag</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>cv_bridge</depend>
  <depend>image_transport</depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz</exec_depend>
  <test_depend>rostest</test_depend>
</package>

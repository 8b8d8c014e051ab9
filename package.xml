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

  <!-- Every key below is a rosdep key, so rosdep check on this package names what
       is missing. Keys from ros/rosdistro rosdep/base.yaml and python.yaml,
       or ROS packages; mujoco, libtorch, libseccomp-dev, libopenblas0-pthread and
       (on Ubuntu) urdfdom have no upstream key and are defined in config/rosdep.yaml,
       which has to be added to rosdep's sources (README, "Dependencies and rosdep"). -->

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <!-- pkg_check_modules() (libseccomp ships a pkg-config file, no CMake config) -->
  <build_depend>pkg-config</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <!-- ROS packages (find_package(catkin COMPONENTS ...)) -->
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

  <!-- System libraries, one per find_package() outside catkin -->
  <depend>eigen</depend>               <!-- Eigen3 -->
  <depend>yaml-cpp</depend>            <!-- yaml-cpp -->
  <!-- urdfdom: Debian's rosdep key (and the package catkin_lint knows on Debian);
       base.yaml calls the same library liburdfdom-dev, and config/rosdep.yaml maps
       urdfdom to it for Ubuntu -->
  <depend>urdfdom</depend>
  <depend>libopencv-dev</depend>       <!-- OpenCV core, imgproc, calib3d -->
  <!-- apriltag: Debian's key (libapriltag-dev); on Noetic the released ROS package
       ros-noetic-apriltag -->
  <depend>apriltag</depend>
  <depend>curl</depend>                <!-- CURL, the LLM client -->
  <depend>nlohmann-json-dev</depend>   <!-- nlohmann_json -->
  <!-- MuJoCo 2.2.2: Debian 12's libmujoco-dev (config/rosdep.yaml); elsewhere
       built from the 2.2.2 sources and found with -Dmujoco_DIR (README) -->
  <depend>mujoco</depend>
  <!-- libtorch >= 1.13, CPU: Debian 12's libtorch-dev (config/rosdep.yaml); elsewhere
       the cxx11-ABI zip from pytorch.org, found with -DTorch_DIR (README) -->
  <depend>libtorch</depend>
  <!-- headless rendering for the simulated camera: EGL + Mesa (config/rosdep.yaml) -->
  <depend>egl-mesa</depend>
  <!-- the sandbox that evaluates generated gesture costs -->
  <depend>libseccomp-dev</depend>

  <!-- Run time -->
  <!-- OpenBLAS for libtorch's BLAS calls (libblas.so.3); the reference BLAS is ~20x slower -->
  <exec_depend>libopenblas0-pthread</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rosbash</exec_depend>      <!-- rosrun -->
  <!-- rostopic, rosservice: the README's commands, scripts/real_gesture_demo.sh -->
  <exec_depend>rostopic</exec_depend>
  <exec_depend>rosservice</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>  <!-- scripts/plot_results.py draws the docs' plots -->

  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
</package>

#!/usr/bin/env bash
# Installs every Debian package MoDex ROS needs to build, test and run.
# Idempotent: a second run installs nothing new.
set -euo pipefail
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
PACKAGES=(
  # build tools and ROS 1 (Debian bookworm packages ROS 1 itself; there is no /opt/ros)
  build-essential cmake catkin ros-core-dev ros-message-generation ros-message-runtime
  libroscpp-dev librosbag-dev libtf2-ros-dev libtf2-eigen-dev liburdf-dev librostest-dev
  python3-rostest python3-rosbag python3-rosservice python3-roslaunch python3-rosmaster
  python3-rostopic python3-catkin-pkg
  # the Python message modules rosservice, rostopic and rosbag need to read this package's types
  python3-std-msgs python3-std-srvs python3-geometry-msgs python3-sensor-msgs python3-visualization-msgs
  python3-rosgraph-msgs python3-diagnostic-msgs
  ros-robot-state-publisher rviz rosbash
  libsensor-msgs-dev libgeometry-msgs-dev libvisualization-msgs-dev libstd-srvs-dev
  libdiagnostic-msgs-dev libros-rosgraph-msgs-dev libstd-msgs-dev
  # simulation: MuJoCo 2.2.2 and what its CMake config needs but does not pull in
  libmujoco-dev libqhull-dev libgl-dev
  # numerics; OpenBLAS replaces the reference BLAS that libtorch would otherwise link
  libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libopenblas0-pthread
  # the networks: libtorch (CPU); python3-matplotlib draws the docs' plots
  libtorch-dev python3-matplotlib
  # the real setup: camera images, AprilTags, diagnostics; the LLM client's HTTP
  libopencv-dev libcv-bridge-dev libimage-transport-dev libapriltag-dev
  libdiagnostic-updater-dev libcurl4-openssl-dev
  # the simulated camera: MuJoCo's offscreen renderer on a headless EGL context,
  # Mesa's surfaceless platform and llvmpipe software rasteriser (no display, no GPU)
  libegl-dev libegl1 libegl-mesa0 libgl1-mesa-dri
  # the cost sandbox's system-call filter (untrusted, LLM-written cost functions)
  libseccomp-dev pkg-config
  libgtest-dev
)
if ! dpkg -s "${PACKAGES[@]}" >/dev/null 2>&1; then
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${PACKAGES[@]}"
fi

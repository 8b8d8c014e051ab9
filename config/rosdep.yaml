# rosdep definitions for the dependencies of modex that ros/rosdistro's
# rosdep/base.yaml has no key for. Add this file to rosdep's sources once:
#   echo "yaml file://$(realpath config/rosdep.yaml)" | sudo tee /etc/ros/rosdep/sources.list.d/50-modex.list
#   rosdep update
# A key without an entry for a platform is not packaged there: on Ubuntu 20.04
# (ROS Noetic) MuJoCo 2.2.2 and libtorch are installed by hand (README,
# "Building on ROS Noetic") and skipped with  --skip-keys "mujoco libtorch".

# MuJoCo 2.2.2; its CMake config needs qhull's headers and OpenGL, which
# libmujoco-dev does not pull in.
mujoco:
  debian:
    bookworm: [libmujoco-dev, libqhull-dev, libgl-dev]

# libtorch (C++ API, CPU), 1.13 or newer, C++11 ABI.
libtorch:
  debian:
    bookworm: [libtorch-dev]

# libseccomp, for the sandbox that evaluates generated gesture costs.
libseccomp-dev:
  debian: [libseccomp-dev]
  ubuntu: [libseccomp-dev]

# OpenBLAS (pthread build) as the system libblas.so.3, which libtorch calls.
libopenblas0-pthread:
  debian: [libopenblas0-pthread]
  ubuntu: [libopenblas0-pthread]

# Debian's rosdep calls urdfdom by this name; base.yaml only has liburdfdom-dev.
urdfdom:
  debian: [liburdfdom-dev]
  ubuntu: [liburdfdom-dev]

# Headless OpenGL for the simulated camera (modex_render): EGL and Mesa's drivers,
# whose surfaceless platform and llvmpipe software rasteriser need no display or GPU.
egl-mesa:
  debian: [libegl-dev, libegl1, libegl-mesa0, libgl1-mesa-dri]
  ubuntu: [libegl-dev, libegl1, libegl-mesa0, libgl1-mesa-dri]

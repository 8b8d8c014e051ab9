// A pinhole camera rendered from a MuJoCo scene with MuJoCo 2.2's offscreen
// renderer (on a GlContext): what a real camera would see of the scene,
// fingers occluding the object included, and nothing else. Textures named
// apriltag_<family>_<id> are drawn with the family's bits (the scenes of
// scripts/generate_hand_models.py leave them blank). ROS-free.
#pragma once
#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <cstdint>
#include <string>

#include "modex/render/gl_context.h"

namespace modex::render {

// sensor_msgs/CameraInfo's K for an image of width x height, pixel centres at
// integers (OpenCV's convention). MuJoCo draws square pixels: fx must equal fy.
struct Intrinsics {
  int width = 640, height = 480;
  // a RealSense D415's colour stream at 640x480 (a typical factory calibration)
  double fx = 615.0, fy = 615.0, cx = 320.0, cy = 240.0;
  std::string problem() const;  // "" when usable
};

struct Effects {
  double noise_sigma = 0.0;  // Gaussian noise, grey levels (0 = none)
  double blur_sigma = 0.0;   // Gaussian blur, pixels (0 = none)
  std::uint64_t seed = 1;    // the noise of frame k is drawn from (seed, k): reproducible
  // Multisample anti-aliasing (MuJoCo's offsamples), 0 = off: in a software
  // rasteriser 4 (MuJoCo's default) takes 3.5x the frame time (47 ms instead of
  // 13 ms here, docs/real_inhand.md), too slow for 30 Hz, and the tracker's
  // poses come out the same (test_object_scene); blur_sigma stands in for the lens.
  int antialias_samples = 0;
  std::string problem() const;
};

// Fills every texture named apriltag_<family>_<id> of `m` with that tag (its
// white ring included) from the apriltag library's family, the image's top
// row first. A bad family or id: modex::Error naming the texture. Returns how many.
int drawTagTextures(mjModel* m);

// The camera's pose: its optical frame (x right, y down, z along the view) in
// the world, placed at `eye` looking at `target`, the image's up as close to
// `up` as the view allows. eye == target or up along the view: modex::Error.
Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                         const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

// Where the simulated camera stands by default: 0.40 m above the palm of the
// upturned XHAND (models/xhand/scene_*.xml), looking straight down, the
// image's up along the fingers (world +y). A D415 sees from 0.3 m on.
struct Placement {
  Eigen::Vector3d eye{-0.005, 0.055, 0.40};
  Eigen::Vector3d target{-0.005, 0.055, 0.0};
  Eigen::Vector3d up{0.0, 1.0, 0.0};
  Eigen::Isometry3d pose() const { return lookAt(eye, target, up); }
};

// A placement from a YAML file with `position`, `look_at` and `up` (3 numbers each,
// world, m; a key left out keeps the default's), as sim_camera_node's parameters of
// the same names: config/cameras/<name>.yaml. `name_or_path` is a name there or a
// path. A missing file, a bad key or value, or a pose lookAt refuses: modex::Error
// naming the file and the key.
Placement loadPlacement(const std::string& name_or_path, const std::string& package_root);

class SceneCamera {
 public:
  // Renders its own copy of `model` (tag textures drawn, drawTagTextures); the
  // mjData given to render must be of `model` or a copy of it. The context must
  // be current. Bad intrinsics or effects, a bad tag texture, or an image
  // larger than the model's offscreen buffer (<visual><global offwidth/offheight>):
  // modex::Error saying which.
  SceneCamera(const mjModel* model, const Intrinsics& intrinsics, const Effects& effects = {});
  ~SceneCamera();
  SceneCamera(const SceneCamera&) = delete;
  SceneCamera& operator=(const SceneCamera&) = delete;

  void setPose(const Eigen::Isometry3d& world_T_optical);
  const Eigen::Isometry3d& pose() const { return pose_; }
  const Intrinsics& intrinsics() const { return intrinsics_; }

  // One frame of the scene in state `d` (after mj_forward or mj_step): CV_8UC3
  // RGB, top row first; effects applied (frame k of this camera's noise).
  cv::Mat renderRgb(const mjData* d);
  // The same as mono8 (luma of the RGB).
  cv::Mat renderGrey(const mjData* d);
  std::uint64_t frames() const { return frames_; }

 private:
  mjModel* model_ = nullptr;  // the camera's copy
  Intrinsics intrinsics_;
  Effects effects_;
  Eigen::Isometry3d pose_ = Eigen::Isometry3d::Identity();
  mjvScene scene_;
  mjvOption option_;
  mjvCamera camera_;
  mjrContext context_;
  std::uint64_t frames_ = 0;
};

}  // namespace modex::render

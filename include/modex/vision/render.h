// Synthetic camera images of AprilTags, drawn from the family's own bit
// patterns and a known pose: the ground truth for tests and the benchmark.
#pragma once
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "modex/vision/tracker.h"

namespace modex::vision {

struct RenderedTag {
  std::string family = "tag36h11";
  int id = 0;
  double size = 0.05;  // black border edge, metres
  Eigen::Isometry3d camera_T_tag = Eigen::Isometry3d::Identity();  // tag frame as in tracker.h
};

struct RenderOptions {
  std::uint8_t background = 110;
  double paper_margin_cells = 2.0;  // white paper around the pattern, in bit cells
  int supersample = 4;              // drawn at this many times the resolution, then box-filtered
  double noise_sigma = 0.0;         // Gaussian noise, grey levels
  double blur_sigma = 0.0;          // Gaussian blur, pixels
  std::uint64_t seed = 1;
};

// Draws the tags (back-facing ones skipped, far ones first) through the
// camera, lens distortion included. Returns CV_8UC1 of camera.width x height.
cv::Mat renderTags(const CameraModel& camera, const std::vector<RenderedTag>& tags, const RenderOptions& options = {});

// A pose looking at a tag: tag centre at p (camera frame), tag facing the
// camera and turned by yaw (state definition), then tilted about the tag's own
// x and y axes by tilt_x, tilt_y (radians).
Eigen::Isometry3d facingPose(const Eigen::Vector3d& p, double yaw, double tilt_x = 0.0, double tilt_y = 0.0);

}  // namespace modex::vision

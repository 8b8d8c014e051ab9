// Tag and object poses from one camera image, and the paper's real-world
// object state (image position normalised to [0,1] and rotation about the
// tag's z axis).
//
// Frames
//   camera: the optical frame (x right, y down, z forward along the view), as
//           sensor_msgs/CameraInfo's K assumes.
//   tag:    origin at the centre of the tag; x to the right and y up as the
//           tag is printed and read; z = x cross y points out of the printed
//           face towards whoever looks at it (apriltag_ros uses the same).
//   object: a bundle's own frame; each of its tags is placed in it by
//           BundleTagSpec::object_T_tag. A single tag's object frame is the tag frame.
//
// Pose
//   Corner points are undistorted with OpenCV (cv::undistortPoints, the
//   CameraInfo plumb_bob / rational_polynomial coefficients) to ideal pinhole
//   pixels. One tag: cv::solvePnPGeneric with SOLVEPNP_IPPE_SQUARE (exact for
//   four coplanar corners of a square, returns both mirror solutions; the one
//   with the smaller reprojection error is kept). A bundle: every visible
//   corner of its tags in one PnP, started from the best single-tag pose and
//   refined by Levenberg-Marquardt (cv::solvePnPRefineLM).
//
// ObjectState (the paper's state of the object)
//   u, v: the projection of the object frame's origin (the tag centre, or the
//         bundle's origin) into the raw (distorted) image, as a fraction of
//         the image: u = (x + 0.5) / width, v = (y + 0.5) / height with x, y
//         pixel coordinates (centres at integers), so 0 and 1 are the image's
//         left/top and right/bottom edges. Not clamped: a bundle whose origin
//         projects outside the image gives values outside [0, 1].
//   yaw:  rotation about the object's own z axis relative to the reference
//         orientation "facing the camera, upright": object x along the image's
//         +u, object y along -v (up in the image), object z towards the camera
//         (R_ref = diag(1, -1, -1) in the camera frame). With
//         R_rel = R_ref^T * R_camera_object, yaw is the twist of R_rel about z
//         (swing-twist decomposition): yaw = atan2(R_rel(1,0) - R_rel(0,1),
//         R_rel(0,0) + R_rel(1,1)) in (-pi, pi]. A tag facing the camera and
//         turned counter-clockwise (as seen in the image) by theta has yaw theta;
//         tilting the tag about its x or y axis leaves yaw unchanged.
#pragma once
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "modex/vision/config.h"
#include "modex/vision/detector.h"

namespace modex::vision {

// A pinhole camera with lens distortion, as in sensor_msgs/CameraInfo.
struct CameraModel {
  int width = 0, height = 0;  // pixels; 0 means unknown (then not checked against the image)
  cv::Matx33d K = cv::Matx33d::eye();
  std::vector<double> D;  // 0, 4, 5, 8, 12 or 14 coefficients (OpenCV order); empty: none

  static CameraModel pinhole(int width, int height, double fx, double fy, double cx, double cy);
  // Throws modex::Error naming what is wrong (fx or fy not > 0, non-finite
  // entries, a distortion vector of unusable length).
  void validate() const;
};

struct ObjectState {
  double u = 0.0, v = 0.0, yaw = 0.0;
  bool visible = false;
};

struct TrackedPose {
  std::string name;
  bool bundle = false;
  Eigen::Isometry3d camera_T_object = Eigen::Isometry3d::Identity();
  std::vector<int> tag_ids;          // the tags that gave this pose
  double reprojection_rms_px = 0.0;  // over the corners used, in undistorted pixels
  ObjectState state;
};

struct FrameResult {
  std::vector<Detection> detections;  // all decoded tags, known or not
  std::vector<TrackedPose> poses;     // one per configured tag / bundle seen in this frame
  std::vector<int> unknown_ids;       // ids seen but not configured (ignored)
  int duplicates = 0;                 // extra detections of an id already seen in the frame
};

// State yaw of a rotation in the camera frame, as defined above.
double stateYaw(const Eigen::Matrix3d& camera_R_object);
// State u, v of a camera-frame point (must be in front of the camera).
cv::Point2d normalisedImagePosition(const Eigen::Vector3d& p_camera, const CameraModel& camera);

class TagTracker {
 public:
  explicit TagTracker(TrackerConfig config);  // validates; throws modex::Error

  // grey: CV_8UC1. Throws modex::Error for a wrong image type, an empty
  // image, an invalid camera or an image whose size differs from the camera's.
  FrameResult process(const cv::Mat& grey, const CameraModel& camera);

  const TrackerConfig& config() const { return config_; }
  // Names of the poses this tracker can give (tags, then bundles).
  std::vector<std::string> names() const;
  // Running counts since construction: unknown ids by id, and frames processed.
  const std::map<int, std::uint64_t>& unknownCounts() const { return unknown_counts_; }
  std::uint64_t unknownTotal() const { return unknown_total_; }
  std::uint64_t frames() const { return frames_; }

 private:
  TrackerConfig config_;
  TagDetector detector_;
  std::map<int, double> size_of_id_;  // every configured id: its size
  std::map<int, std::uint64_t> unknown_counts_;
  std::uint64_t unknown_total_ = 0, frames_ = 0;
};

// Image encodings (sensor_msgs names) the tracker accepts (not depth's 16UC1 / 32FC1).
std::vector<std::string> supportedEncodings();
bool isSupportedEncoding(const std::string& encoding);
// Grey CV_8UC1 view or copy of an image in one of supportedEncodings()
// (mono16 is scaled by 1/256). Throws modex::Error naming the encoding when it
// is not supported, or when the data's type does not match the encoding.
cv::Mat toGrey(const cv::Mat& image, const std::string& encoding);

// Draws the detections (known: green, unknown: red, with ids) and the poses
// (axes: x red, y green, z blue; the name) onto a BGR image.
void drawResult(cv::Mat& bgr, const FrameResult& result, const CameraModel& camera, const TrackerConfig& config);

}  // namespace modex::vision

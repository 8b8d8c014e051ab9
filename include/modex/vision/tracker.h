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

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "modex/vision/config.h"
#include "modex/vision/detector.h"

namespace modex::vision {

// A pinhole camera with lens distortion, as in sensor_msgs/CameraInfo.
struct CameraModel {
  int width = 0, height = 0;  // pixels: the calibrated resolution, 1..kMaxImageSide
  cv::Matx33d K = cv::Matx33d::eye();
  std::vector<double> D;  // 0, 4, 5, 8, 12 or 14 coefficients (OpenCV order); empty: none

  static CameraModel pinhole(int width, int height, double fx, double fy, double cx, double cy);
  // What is wrong ("" when nothing): a size of 0 (a CameraInfo without its
  // resolution is not usable: the image size could not be checked) or above
  // kMaxImageSide, fx or fy not > 0, non-finite entries, K's last row, a
  // distortion vector of unusable length or with non-finite entries.
  std::string problem() const;
  // Throws modex::Error with problem() when there is one.
  void validate() const;
};

// Why a CameraInfo cannot be used for detection at this decimation ("" when
// it can): the camera's problem(), a distortion_model other than plumb_bob
// (5 coefficients), rational_polynomial (8) or "" (none, D empty), or an image
// size the detector must not be given.
std::string cameraInfoProblem(const CameraModel& camera, const std::string& distortion_model, double decimation);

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

// The yaw's reference orientation by default: facing the camera, upright
// (R_ref = diag(1, -1, -1) in the camera frame, as defined above). It equals the world's
// axes seen by a camera straight above, its image's up along world +y.
Eigen::Matrix3d cameraFacingReference();
// State yaw of a rotation in the camera frame: the twist about the object's z of
// R_refᵀ · camera_R_object, R_ref = camera_R_reference (the reference frame's axes in
// the camera frame). A camera at a slant should be given its world (or hand) frame as
// the reference: relative to the camera-facing one, a tilt of the object adds to the
// yaw once the camera looks at it from the side (docs/vision.md).
double stateYaw(const Eigen::Matrix3d& camera_R_object,
                const Eigen::Matrix3d& camera_R_reference = cameraFacingReference());
// State u, v of a camera-frame point (must be in front of the camera).
cv::Point2d normalisedImagePosition(const Eigen::Vector3d& p_camera, const CameraModel& camera);

class TagTracker {
 public:
  explicit TagTracker(TrackerConfig config);  // validates; throws modex::Error

  // grey: CV_8UC1. Throws modex::Error for a wrong image type, an empty
  // image, an invalid camera, an image whose size differs from the camera's
  // or one the detector must not be given (imageSizeProblem).
  FrameResult process(const cv::Mat& grey, const CameraModel& camera);

  const TrackerConfig& config() const { return config_; }
  // The yaw's reference (stateYaw): the reference frame's axes in the camera frame.
  // Not a rotation (orthonormal, det +1, finite, within 1e-6): modex::Error, unchanged.
  void setYawReference(const Eigen::Matrix3d& camera_R_reference);
  const Eigen::Matrix3d& yawReference() const { return yaw_reference_; }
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
  Eigen::Matrix3d yaw_reference_ = cameraFacingReference();
};

// Image encodings (sensor_msgs names) the tracker accepts (not depth's 16UC1 / 32FC1).
std::vector<std::string> supportedEncodings();
bool isSupportedEncoding(const std::string& encoding);
// Bytes per pixel of a supported encoding; 0 for any other.
int bytesPerPixel(const std::string& encoding);

// A sensor_msgs/Image's description of its bytes, without ROS. Fields are
// 64-bit so that products of the message's 32-bit fields cannot overflow.
struct ImageLayout {
  std::string encoding;
  std::uint64_t width = 0, height = 0, step = 0;  // step: bytes per row
  std::uint64_t data_size = 0;                     // bytes actually there
};

enum class ImageFault {
  none,
  encoding,         // not one of supportedEncodings()
  size,             // a side of 0, too small for the detector, or too large
  layout,           // step shorter than a row or not whole channels, height x step != data size
  camera_mismatch,  // not the size of the CameraInfo in use
};

struct ImageCheck {
  ImageFault fault = ImageFault::none;
  std::string reason;  // names the field and its value; empty when accepted
  bool ok() const { return fault == ImageFault::none; }
};

// Everything that must hold before an image's bytes are read or handed to
// the detector, checked in this order: a supported encoding; each side
// within imageSizeProblem()'s limits at this decimation; step at least
// width x bytes per pixel and a whole number of channels; height x step equal
// to data_size; the camera's width and height. The node passes nothing to
// the detector that this did not accept.
ImageCheck checkImage(const ImageLayout& image, double decimation, const CameraModel& camera);

// Accepted and refused inputs over a sliding window of time, so that
// diagnostics tell what happens now, not since start-up. Times are seconds on
// any monotonic clock. Counts are kept in 20 buckets of window / 20 each
// (bounded memory at any input rate), so "the last window seconds" is exact
// to one bucket.
class RecentRefusals {
 public:
  explicit RecentRefusals(double window_s = 10.0);  // throws modex::Error unless finite and > 0
  void accepted(double t);
  void refused(double t, const std::string& reason);

  struct Summary {
    std::uint64_t accepted = 0, refused = 0;
    std::string last_reason;  // the latest refusal within the window; empty if none
  };
  Summary recent(double now) const;
  double window() const { return window_; }

 private:
  static constexpr int kBuckets = 20;
  struct Bucket {
    std::int64_t index = std::numeric_limits<std::int64_t>::min();
    std::uint64_t accepted = 0, refused = 0;
  };
  Bucket& bucket(double t);
  std::int64_t indexOf(double t) const;
  double window_, width_;
  std::array<Bucket, kBuckets> buckets_{};
  std::string last_reason_;
  std::int64_t last_refused_index_ = std::numeric_limits<std::int64_t>::min();
};
// Grey CV_8UC1 view or copy of an image in one of supportedEncodings()
// (mono16 is scaled by 1/256). Throws modex::Error naming the encoding when it
// is not supported, or when the data's type does not match the encoding.
cv::Mat toGrey(const cv::Mat& image, const std::string& encoding);

// Draws the detections (known: green, unknown: red, with ids) and the poses
// (axes: x red, y green, z blue; the name) onto a BGR image.
void drawResult(cv::Mat& bgr, const FrameResult& result, const CameraModel& camera, const TrackerConfig& config);

}  // namespace modex::vision

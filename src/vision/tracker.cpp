// Tag and bundle poses, the object state, image conversion and drawing.
#include "modex/vision/tracker.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "modex/core/error.h"

namespace modex::vision {
namespace {

// Tag-frame corners in the detector's order (bottom-left, bottom-right,
// top-right, top-left; x right, y up).
std::array<cv::Point3d, 4> tagCorners(double size) {
  const double h = size / 2;
  return {cv::Point3d(-h, -h, 0), cv::Point3d(h, -h, 0), cv::Point3d(h, h, 0), cv::Point3d(-h, h, 0)};
}

Eigen::Isometry3d toIsometry(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R(r, c);
    T.translation()(r) = tvec[r];
  }
  return T;
}

void toRvecTvec(const Eigen::Isometry3d& T, cv::Vec3d* rvec, cv::Vec3d* tvec) {
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = T.linear()(r, c);
    (*tvec)[r] = T.translation()(r);
  }
  cv::Rodrigues(R, *rvec);
}

cv::Point3d apply(const Eigen::Isometry3d& T, const cv::Point3d& p) {
  const Eigen::Vector3d q = T * Eigen::Vector3d(p.x, p.y, p.z);
  return {q.x(), q.y(), q.z()};
}

// RMS reprojection error of object points under a pose, ideal pinhole (the
// image points are already undistorted).
double rmsError(const std::vector<cv::Point3d>& obj, const std::vector<cv::Point2d>& img, const cv::Matx33d& K,
                const Eigen::Isometry3d& camera_T_object) {
  double sum = 0;
  for (size_t i = 0; i < obj.size(); ++i) {
    const Eigen::Vector3d p = camera_T_object * Eigen::Vector3d(obj[i].x, obj[i].y, obj[i].z);
    if (p.z() <= 0) return std::numeric_limits<double>::infinity();
    const double x = K(0, 0) * p.x() / p.z() + K(0, 2), y = K(1, 1) * p.y() / p.z() + K(1, 2);
    sum += (x - img[i].x) * (x - img[i].x) + (y - img[i].y) * (y - img[i].y);
  }
  return std::sqrt(sum / obj.size());
}

// %.9g: the value exactly enough to tell -1.00000001 from -1
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// A received string in a message: control bytes escaped, long ones cut, so a
// log line stays one readable line whatever a sender put there.
std::string printable(const std::string& s) {
  constexpr size_t kMax = 64;
  std::string out;
  for (size_t i = 0; i < s.size() && i < kMax; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (s.size() > kMax) out += "... (" + std::to_string(s.size()) + " bytes)";
  return out;
}

std::string sizeMismatch(std::uint64_t width, std::uint64_t height, const CameraModel& camera) {
  return "image is " + std::to_string(width) + "x" + std::to_string(height) + " but the CameraInfo is " +
         std::to_string(camera.width) + "x" + std::to_string(camera.height) +
         " (CameraInfo for another resolution, or binning/ROI not applied)";
}

bool hasDistortion(const CameraModel& c) {
  return std::any_of(c.D.begin(), c.D.end(), [](double d) { return d != 0.0; });
}

}  // namespace

CameraModel CameraModel::pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.K = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  return c;
}

std::string CameraModel::problem() const {
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(K.val[i])) return "camera: K[" + std::to_string(i) + "] = " + num(K.val[i]) + " is not finite";
  }
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) {
    return "camera: focal lengths fx = " + num(K(0, 0)) + ", fy = " + num(K(1, 1)) +
           " (expected > 0; an all-zero CameraInfo means the camera is not calibrated)";
  }
  if (K(2, 2) != 1.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0) {
    return "camera: K's last row is [" + num(K(2, 0)) + " " + num(K(2, 1)) + " " + num(K(2, 2)) + "] (must be [0 0 1])";
  }
  const size_t n = D.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    return "camera: " + std::to_string(n) + " distortion coefficients (expected 0, 4, 5, 8, 12 or 14)";
  }
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(D[i])) return "camera: D[" + std::to_string(i) + "] = " + num(D[i]) + " is not finite";
  }
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (width <= 0 || height <= 0) {
    return "camera: image size " + size + " (a CameraInfo must give the resolution it was calibrated at; " +
           "without it the image size cannot be checked)";
  }
  if (width > kMaxImageSide || height > kMaxImageSide) {
    return "camera: image size " + size + " (at most " + std::to_string(kMaxImageSide) + " px a side)";
  }
  return "";
}

void CameraModel::validate() const {
  const std::string why = problem();
  if (!why.empty()) throw Error(why);
}

std::string cameraInfoProblem(const CameraModel& camera, const std::string& model, double decimation) {
  const size_t n = camera.D.size();
  if (model == "plumb_bob" || model == "rational_polynomial") {
    const size_t want = model == "plumb_bob" ? 5 : 8;
    if (n != want) {
      return "distortion_model '" + model + "' has " + std::to_string(want) + " coefficients, D has " + std::to_string(n);
    }
  } else if (model.empty()) {
    if (n != 0) return "D has " + std::to_string(n) + " coefficients but distortion_model is empty";
  } else {
    return "distortion_model '" + printable(model) + "' (expected plumb_bob or rational_polynomial)";
  }
  std::string why = camera.problem();
  if (why.empty()) {
    why = imageSizeProblem(static_cast<std::uint64_t>(camera.width), static_cast<std::uint64_t>(camera.height), decimation);
    if (!why.empty()) why = "camera: " + why;
  }
  return why;
}

Eigen::Matrix3d cameraFacingReference() { return Eigen::Vector3d(1, -1, -1).asDiagonal(); }

double stateYaw(const Eigen::Matrix3d& camera_R_object, const Eigen::Matrix3d& camera_R_reference) {
  const Eigen::Matrix3d R = camera_R_reference.transpose() * camera_R_object;
  return std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1));
}

void TagTracker::setYawReference(const Eigen::Matrix3d& R) {
  if (!R.allFinite() || !(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-6) ||
      std::abs(R.determinant() - 1.0) > 1e-6) {
    throw Error("tracker: the yaw reference is not a rotation (orthonormal, determinant 1, finite)");
  }
  yaw_reference_ = R;
}

cv::Point2d normalisedImagePosition(const Eigen::Vector3d& p, const CameraModel& camera) {
  if (camera.width <= 0 || camera.height <= 0) throw Error("normalised position needs the camera's image size");
  std::vector<cv::Point3d> obj{cv::Point3d(p.x(), p.y(), p.z())};
  std::vector<cv::Point2d> img;
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera.K, camera.D, img);
  return {(img[0].x + 0.5) / camera.width, (img[0].y + 0.5) / camera.height};
}

TagTracker::TagTracker(TrackerConfig config) : config_((validate(config), std::move(config))), detector_(config_.detector) {
  for (const auto& t : config_.tags) size_of_id_[t.id] = t.size;
  for (const auto& b : config_.bundles) {
    for (const auto& t : b.tags) size_of_id_[t.id] = t.size;
  }
}

std::vector<std::string> TagTracker::names() const {
  std::vector<std::string> v;
  for (const auto& t : config_.tags) v.push_back(t.name);
  for (const auto& b : config_.bundles) v.push_back(b.name);
  return v;
}

FrameResult TagTracker::process(const cv::Mat& grey, const CameraModel& camera) {
  if (grey.empty()) throw Error("tracker: the image is empty");
  if (grey.type() != CV_8UC1) throw Error("tracker: expected a grey CV_8UC1 image (convert with toGrey)");
  camera.validate();
  if (camera.width != grey.cols || camera.height != grey.rows) {
    throw Error("tracker: " + sizeMismatch(grey.cols, grey.rows, camera));
  }
  const CameraModel& cam = camera;
  ++frames_;
  FrameResult result;
  result.detections = detector_.detect(grey);

  // Known ids: the strongest detection of each; the rest counted and ignored.
  std::map<int, const Detection*> known;
  for (const auto& d : result.detections) {
    if (!size_of_id_.count(d.id)) {
      result.unknown_ids.push_back(d.id);
      ++unknown_counts_[d.id];
      ++unknown_total_;
      continue;
    }
    auto it = known.find(d.id);
    if (it == known.end()) {
      known[d.id] = &d;
    } else {
      ++result.duplicates;
      if (d.decision_margin > it->second->decision_margin) it->second = &d;
    }
  }
  if (known.empty()) return result;

  // Undistort every known corner once, to ideal pixels of the same K.
  std::map<int, std::array<cv::Point2d, 4>> ideal;
  {
    std::vector<cv::Point2d> raw, und;
    for (const auto& [id, d] : known) raw.insert(raw.end(), d->corners.begin(), d->corners.end());
    if (hasDistortion(cam)) {
      cv::undistortPoints(raw, und, cam.K, cam.D, cv::noArray(), cam.K,
                          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
    } else {
      und = raw;
    }
    size_t k = 0;
    for (const auto& [id, d] : known) {
      for (int c = 0; c < 4; ++c) ideal[id][c] = und[k++];
    }
  }

  // Each visible tag alone: IPPE for a square (both mirror solutions, best kept).
  std::map<int, Eigen::Isometry3d> tag_pose;
  std::map<int, double> tag_rms;
  for (const auto& [id, d] : known) {
    const double s = size_of_id_.at(id);
    const auto& p = ideal[id];
    // IPPE_SQUARE wants (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2): top-left first
    const std::vector<cv::Point3d> obj{{-s / 2, s / 2, 0}, {s / 2, s / 2, 0}, {s / 2, -s / 2, 0}, {-s / 2, -s / 2, 0}};
    const std::vector<cv::Point2d> img{p[3], p[2], p[1], p[0]};
    std::vector<cv::Mat> rvecs, tvecs;
    std::vector<double> errs;
    int n = 0;
    try {
      n = cv::solvePnPGeneric(obj, img, cam.K, cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE, cv::noArray(),
                              cv::noArray(), errs);
    } catch (const cv::Exception&) {
      n = 0;  // degenerate quad (collinear corners): no pose for this tag
    }
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) {
      const Eigen::Isometry3d T = toIsometry(cv::Vec3d(rvecs[i]), cv::Vec3d(tvecs[i]));
      const double e = rmsError(obj, img, cam.K, T);
      if (e < best && T.translation().z() > 0 && T.matrix().allFinite()) {
        best = e;
        tag_pose[id] = T;
        tag_rms[id] = e;
      }
    }
  }

  auto finish = [&](TrackedPose& tp) {
    tp.state.visible = true;
    const cv::Point2d uv = normalisedImagePosition(tp.camera_T_object.translation(), cam);
    tp.state.u = uv.x;
    tp.state.v = uv.y;
    tp.state.yaw = stateYaw(tp.camera_T_object.linear(), yaw_reference_);
    // extreme intrinsics or distortion can overflow: a pose that is not finite is no pose
    if (!tp.camera_T_object.matrix().allFinite() || !std::isfinite(tp.state.u) || !std::isfinite(tp.state.v) ||
        !std::isfinite(tp.state.yaw)) {
      return;
    }
    result.poses.push_back(tp);
  };

  for (const auto& t : config_.tags) {
    auto it = tag_pose.find(t.id);
    if (it == tag_pose.end()) continue;
    TrackedPose tp;
    tp.name = t.name;
    tp.camera_T_object = it->second;
    tp.tag_ids = {t.id};
    tp.reprojection_rms_px = tag_rms[t.id];
    finish(tp);
  }

  for (const auto& b : config_.bundles) {
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    std::vector<Eigen::Isometry3d> starts;
    TrackedPose tp;
    tp.name = b.name;
    tp.bundle = true;
    for (const auto& t : b.tags) {
      auto it = tag_pose.find(t.id);
      if (it == tag_pose.end()) continue;
      const auto corners = tagCorners(t.size);
      for (int c = 0; c < 4; ++c) {
        obj.push_back(apply(t.object_T_tag, corners[c]));
        img.push_back(ideal[t.id][c]);
      }
      starts.push_back(it->second * t.object_T_tag.inverse());
      tp.tag_ids.push_back(t.id);
    }
    if (starts.empty()) continue;
    // Start from the single-tag pose that best explains all the corners.
    Eigen::Isometry3d best = starts[0];
    double best_err = std::numeric_limits<double>::infinity();
    for (const auto& s : starts) {
      const double e = rmsError(obj, img, cam.K, s);
      if (e < best_err) {
        best_err = e;
        best = s;
      }
    }
    if (starts.size() > 1) {
      cv::Vec3d rvec, tvec;
      toRvecTvec(best, &rvec, &tvec);
      cv::Mat r(rvec), t(tvec);
      cv::solvePnPRefineLM(obj, img, cam.K, cv::noArray(), r, t);
      const Eigen::Isometry3d refined = toIsometry(cv::Vec3d(r), cv::Vec3d(t));
      const double e = rmsError(obj, img, cam.K, refined);
      if (refined.matrix().allFinite() && e <= best_err) {
        best = refined;
        best_err = e;
      }
    }
    tp.camera_T_object = best;
    tp.reprojection_rms_px = best_err;
    finish(tp);
  }
  return result;
}

// 16UC1 and 32FC1 are refused on purpose: drivers use them for depth, and a
// depth image remapped here by mistake should fail loudly, not track nothing.
std::vector<std::string> supportedEncodings() { return {"mono8", "8UC1", "mono16", "bgr8", "rgb8", "bgra8", "rgba8"}; }

bool isSupportedEncoding(const std::string& encoding) { return bytesPerPixel(encoding) > 0; }

int bytesPerPixel(const std::string& e) {
  if (e == "mono8" || e == "8UC1") return 1;
  if (e == "mono16") return 2;
  if (e == "bgr8" || e == "rgb8") return 3;
  if (e == "bgra8" || e == "rgba8") return 4;
  return 0;
}

ImageCheck checkImage(const ImageLayout& im, double decimation, const CameraModel& camera) {
  ImageCheck c;
  auto fail = [&c](ImageFault f, std::string why) {
    c.fault = f;
    c.reason = std::move(why);
    return c;
  };
  const std::uint64_t bpp = static_cast<std::uint64_t>(bytesPerPixel(im.encoding));
  if (bpp == 0) {
    std::string list;
    for (const auto& e : supportedEncodings()) list += (list.empty() ? "" : ", ") + e;
    const bool depth = im.encoding == "16UC1" || im.encoding == "32FC1";
    return fail(ImageFault::encoding, "image encoding '" + printable(im.encoding) + "' is not supported (expected one of " +
                                          list + ")" +
                                          (depth ? "; this looks like a depth image: remap image to the colour or infrared stream" : ""));
  }
  const std::string size_why = imageSizeProblem(im.width, im.height, decimation);
  if (!size_why.empty()) return fail(ImageFault::size, size_why);
  // sides are at most kMaxImageSide here and step < 2^32: no product below overflows 64 bits
  const std::uint64_t row = im.width * bpp;
  if (im.step < row) {
    return fail(ImageFault::layout, "step " + std::to_string(im.step) + " is shorter than a row: width " + std::to_string(im.width) +
                                        " x " + std::to_string(bpp) + " bytes ('" + im.encoding + "') = " + std::to_string(row));
  }
  const std::uint64_t channel = im.encoding == "mono16" ? 2 : 1;
  if (im.step % channel != 0) {
    return fail(ImageFault::layout, "step " + std::to_string(im.step) + " is not a whole number of " + std::to_string(channel) +
                                        "-byte channels ('" + im.encoding + "')");
  }
  const std::uint64_t need = im.height * im.step;
  if (im.data_size != need) {
    return fail(ImageFault::layout, "data has " + std::to_string(im.data_size) + " bytes but height x step = " +
                                        std::to_string(im.height) + " x " + std::to_string(im.step) + " = " + std::to_string(need));
  }
  if (im.width != static_cast<std::uint64_t>(camera.width) || im.height != static_cast<std::uint64_t>(camera.height)) {
    return fail(ImageFault::camera_mismatch, sizeMismatch(im.width, im.height, camera));
  }
  return c;
}

RecentRefusals::RecentRefusals(double window_s) : window_(window_s), width_(window_s / kBuckets) {
  if (!std::isfinite(window_s) || !(window_s > 0.0)) throw Error("refusal window must be a finite number of seconds > 0, got " + num(window_s));
}

std::int64_t RecentRefusals::indexOf(double t) const {
  const double i = std::floor(t / width_);
  // a clock far from zero (or not finite) lands in the extreme buckets rather than overflowing
  constexpr double kFar = 4e18;  // leaves room for index - kBuckets
  if (!(i > -kFar)) return static_cast<std::int64_t>(-kFar);
  if (!(i < kFar)) return static_cast<std::int64_t>(kFar);
  return static_cast<std::int64_t>(i);
}

RecentRefusals::Bucket& RecentRefusals::bucket(double t) {
  const std::int64_t i = indexOf(t);
  Bucket& b = buckets_[static_cast<size_t>(((i % kBuckets) + kBuckets) % kBuckets)];
  if (b.index != i) b = Bucket{i, 0, 0};
  return b;
}

void RecentRefusals::accepted(double t) { ++bucket(t).accepted; }

void RecentRefusals::refused(double t, const std::string& reason) {
  ++bucket(t).refused;
  last_reason_ = reason;
  last_refused_index_ = indexOf(t);
}

RecentRefusals::Summary RecentRefusals::recent(double now) const {
  const std::int64_t n = indexOf(now);
  auto inWindow = [n](std::int64_t i) { return i <= n && i > n - kBuckets; };
  Summary s;
  for (const auto& b : buckets_) {
    if (!inWindow(b.index)) continue;
    s.accepted += b.accepted;
    s.refused += b.refused;
  }
  if (inWindow(last_refused_index_)) s.last_reason = last_reason_;
  return s;
}

cv::Mat toGrey(const cv::Mat& image, const std::string& encoding) {
  auto expect = [&](int type, const char* what) {
    if (image.type() != type) {
      throw Error("image encoding '" + encoding + "' needs " + what + " data, got " + std::to_string(image.channels()) +
                  " channel(s) of depth " + std::to_string(image.depth()));
    }
  };
  if (!isSupportedEncoding(encoding)) {
    std::string list;
    for (const auto& e : supportedEncodings()) list += (list.empty() ? "" : ", ") + e;
    const bool depth = encoding == "16UC1" || encoding == "32FC1";
    throw Error("image encoding '" + encoding + "' is not supported (expected one of " + list + ")" +
                (depth ? "; this looks like a depth image: remap image to the colour or infrared stream" : ""));
  }
  if (image.empty()) throw Error("image is empty (encoding '" + encoding + "')");
  cv::Mat grey;
  if (encoding == "mono8" || encoding == "8UC1") {
    expect(CV_8UC1, "8-bit single-channel");
    return image;
  } else if (encoding == "mono16") {
    expect(CV_16UC1, "16-bit single-channel");
    image.convertTo(grey, CV_8U, 1.0 / 256.0);
  } else if (encoding == "bgr8") {
    expect(CV_8UC3, "8-bit 3-channel");
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (encoding == "rgb8") {
    expect(CV_8UC3, "8-bit 3-channel");
    cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
  } else if (encoding == "bgra8") {
    expect(CV_8UC4, "8-bit 4-channel");
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {  // rgba8
    expect(CV_8UC4, "8-bit 4-channel");
    cv::cvtColor(image, grey, cv::COLOR_RGBA2GRAY);
  }
  return grey;
}

void drawResult(cv::Mat& bgr, const FrameResult& result, const CameraModel& camera, const TrackerConfig& config) {
  if (bgr.type() != CV_8UC3) throw Error("drawResult: expected a BGR CV_8UC3 image");
  std::map<int, bool> known;
  for (const auto& t : config.tags) known[t.id] = true;
  for (const auto& b : config.bundles) {
    for (const auto& t : b.tags) known[t.id] = true;
  }
  const int thick = std::max(1, bgr.cols / 640);
  for (const auto& d : result.detections) {
    const cv::Scalar colour = known.count(d.id) ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 255);
    for (int k = 0; k < 4; ++k) {
      cv::line(bgr, d.corners[k], d.corners[(k + 1) % 4], colour, thick, cv::LINE_AA);
    }
    cv::putText(bgr, std::to_string(d.id), d.center, cv::FONT_HERSHEY_SIMPLEX, 0.5 * thick, colour, thick, cv::LINE_AA);
  }
  for (const auto& p : result.poses) {
    double len = 0.02;
    for (const auto& t : config.tags) {
      if (t.name == p.name) len = t.size / 2;
    }
    std::vector<cv::Point3d> axes{{0, 0, 0}, {len, 0, 0}, {0, len, 0}, {0, 0, len}};
    cv::Vec3d rvec, tvec;
    toRvecTvec(p.camera_T_object, &rvec, &tvec);
    std::vector<cv::Point2d> img;
    cv::projectPoints(axes, rvec, tvec, camera.K, camera.D, img);
    const cv::Scalar colours[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
    for (int a = 0; a < 3; ++a) cv::line(bgr, img[0], img[a + 1], colours[a], 2 * thick, cv::LINE_AA);
    cv::putText(bgr, p.name, img[0] + cv::Point2d(6, -6), cv::FONT_HERSHEY_SIMPLEX, 0.5 * thick, cv::Scalar(255, 255, 0), thick,
                cv::LINE_AA);
  }
}

}  // namespace modex::vision

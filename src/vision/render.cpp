// Synthetic tag images: the family's bit pattern on white paper, mapped into
// the image by the plane homography K [r1 r2 t], supersampled, then lens-distorted.
#include "modex/vision/render.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>

#include "modex/core/error.h"

namespace modex::vision {

Eigen::Isometry3d facingPose(const Eigen::Vector3d& p, double yaw, double tilt_x, double tilt_y) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Matrix3d R_ref = Eigen::Vector3d(1, -1, -1).asDiagonal();
  T.linear() = R_ref * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
               Eigen::AngleAxisd(tilt_x, Eigen::Vector3d::UnitX()).toRotationMatrix() *
               Eigen::AngleAxisd(tilt_y, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = p;
  return T;
}

cv::Mat renderTags(const CameraModel& camera, const std::vector<RenderedTag>& tags, const RenderOptions& o) {
  camera.validate();
  if (camera.width <= 0 || camera.height <= 0) throw Error("renderTags: the camera needs an image size");
  if (o.supersample < 1) throw Error("renderTags: supersample must be >= 1");
  const int f = o.supersample;
  // Pixel centres at integers at both resolutions: x_hi = f x + (f - 1) / 2.
  const cv::Matx33d S(f, 0, (f - 1) / 2.0, 0, f, (f - 1) / 2.0, 0, 0, 1);
  const cv::Matx33d K_hi = S * camera.K;
  cv::Mat hi(camera.height * f, camera.width * f, CV_8UC1, cv::Scalar(o.background));

  std::vector<const RenderedTag*> order;
  for (const auto& t : tags) {
    const Eigen::Vector3d z = t.camera_T_tag.linear().col(2);
    if (t.camera_T_tag.translation().z() > 0 && z.dot(t.camera_T_tag.translation()) < 0) order.push_back(&t);
  }
  std::sort(order.begin(), order.end(), [](const RenderedTag* a, const RenderedTag* b) {
    return a->camera_T_tag.translation().norm() > b->camera_T_tag.translation().norm();  // far first
  });

  constexpr int kTexelsPerCell = 24;
  constexpr uint8_t kBlack = 25, kWhite = 235;  // printed ink and paper, not pure 0/255
  for (const RenderedTag* t : order) {
    const cv::Mat bits = tagBitmap(t->family, t->id);
    const FamilyLayout layout = familyLayout(t->family);
    const double m = o.paper_margin_cells;
    const int m_px = static_cast<int>(std::round(m * kTexelsPerCell));
    cv::Mat pattern;
    cv::resize(bits, pattern, cv::Size(), kTexelsPerCell, kTexelsPerCell, cv::INTER_NEAREST);
    cv::Mat texture(pattern.rows + 2 * m_px, pattern.cols + 2 * m_px, CV_8UC1, cv::Scalar(kWhite));
    cv::Mat ink;
    pattern.convertTo(ink, CV_8U, (kWhite - kBlack) / 255.0, kBlack);
    ink.copyTo(texture(cv::Rect(m_px, m_px, pattern.cols, pattern.rows)));
    // texel (a, b) -> tag plane (x right, y up), metres
    const double cell = t->size / layout.width_at_border;
    const double half = texture.cols / 2.0;  // texels from the edge to the centre
    const double k = cell / kTexelsPerCell;
    const cv::Matx33d A(k, 0, k * (0.5 - half), 0, -k, -k * (0.5 - half), 0, 0, 1);
    const Eigen::Matrix3d R = t->camera_T_tag.linear();
    const Eigen::Vector3d p = t->camera_T_tag.translation();
    const cv::Matx33d Rt(R(0, 0), R(0, 1), p.x(), R(1, 0), R(1, 1), p.y(), R(2, 0), R(2, 1), p.z());
    const cv::Matx33d H = K_hi * Rt * A;
    cv::warpPerspective(texture, hi, cv::Mat(H), hi.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }

  cv::Mat ideal;
  if (f > 1) {
    cv::resize(hi, ideal, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
  } else {
    ideal = hi;
  }
  cv::Mat out = ideal;
  if (std::any_of(camera.D.begin(), camera.D.end(), [](double d) { return d != 0.0; })) {
    // Each raw (distorted) pixel looks up where its ray lands in the ideal image.
    std::vector<cv::Point2f> raw, und;
    raw.reserve(static_cast<size_t>(camera.width) * camera.height);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) raw.emplace_back(x, y);
    }
    cv::undistortPoints(raw, und, camera.K, camera.D, cv::noArray(), camera.K,
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
    cv::Mat map(camera.height, camera.width, CV_32FC2, und.data());
    cv::remap(ideal, out, map.clone(), cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(o.background));
  }
  if (o.blur_sigma > 0) cv::GaussianBlur(out, out, cv::Size(), o.blur_sigma);
  if (o.noise_sigma > 0) {
    cv::Mat noise(out.size(), CV_32F);
    cv::RNG rng(o.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, o.noise_sigma);
    cv::Mat f32;
    out.convertTo(f32, CV_32F);
    f32 += noise;
    f32.convertTo(out, CV_8U);  // saturates
  }
  return out;
}

}  // namespace modex::vision

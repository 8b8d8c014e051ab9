// A thin RAII wrapper of the apriltag C library: one family, detection on an
// 8-bit grey image, corners in the library's order.
#pragma once
#include <opencv2/core.hpp>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "modex/vision/config.h"

struct apriltag_detector;
struct apriltag_family;

namespace modex::vision {

// Names accepted as DetectorConfig::family.
std::vector<std::string> knownFamilies();

// The family's tag `id` as a total_width x total_width CV_8UC1 image, one
// pixel per bit cell (0 black, 255 white), drawn from the family's own codes
// and bit layout. Throws modex::Error for an unknown family or id.
cv::Mat tagBitmap(const std::string& family, int id);

struct FamilyLayout {
  int total_width = 0;       // cells across the whole pattern
  int width_at_border = 0;   // cells across the black border square (= the tag's "size")
  int ncodes = 0;
};
FamilyLayout familyLayout(const std::string& family);

struct Detection {
  int id = -1;
  int hamming = 0;
  double decision_margin = 0.0;
  // Image pixels with pixel centres at integers (OpenCV's convention; the
  // library's +0.5 convention is converted). In the library's order,
  // corners[0..3] are the tag's bottom-left, bottom-right, top-right and
  // top-left corners of the black border, seen from the front of the tag.
  std::array<cv::Point2d, 4> corners;
  cv::Point2d center;
};

class TagDetector {
 public:
  explicit TagDetector(const DetectorConfig& config);  // throws modex::Error (unknown family, bad value)
  ~TagDetector();
  TagDetector(const TagDetector&) = delete;
  TagDetector& operator=(const TagDetector&) = delete;

  // grey must be a non-empty CV_8UC1 image (any stride); otherwise modex::Error.
  // Not thread-safe: one call at a time per detector.
  std::vector<Detection> detect(const cv::Mat& grey);

  const DetectorConfig& config() const { return config_; }

 private:
  DetectorConfig config_;
  apriltag_family* family_ = nullptr;
  void (*destroy_family_)(apriltag_family*) = nullptr;
  apriltag_detector* detector_ = nullptr;
};

}  // namespace modex::vision

// What the tag tracker looks for: the detector's settings, the single tags
// and the bundles (objects carrying several tags), loaded from YAML.
// Plain C++17: no ROS header, usable from tools and tests.
#pragma once
#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace modex::vision {

// Settings of the AprilTag detector (apriltag 3 library).
struct DetectorConfig {
  std::string family = "tag36h11";  // tag36h11, tag36h10, tag25h9, tag16h5, tagStandard41h12, ...
  double decimation = 2.0;          // quad_decimate: quads are found on an image this much smaller
  int threads = 1;
  double blur = 0.0;                // quad_sigma: Gaussian blur (>0) or sharpening (<0) before quads
  bool refine_edges = true;         // snaps decimated quads back to the full-resolution edges
  double decode_sharpening = 0.25;
  int max_hamming = 2;              // bit errors corrected (and accepted) when decoding
  double min_decision_margin = 0.0; // detections with a lower margin are dropped (weak, likely false)
};

// A tag tracked on its own; its pose is the tag's frame (see tracker.h).
struct TagSpec {
  int id = -1;
  double size = 0.0;  // metres: edge of the black border square (the detected corners)
  std::string name;
};

// One tag of a bundle: where its frame sits in the object's frame.
struct BundleTagSpec {
  int id = -1;
  double size = 0.0;
  Eigen::Isometry3d object_T_tag = Eigen::Isometry3d::Identity();
};

struct BundleSpec {
  std::string name;
  std::vector<BundleTagSpec> tags;
};

struct TrackerConfig {
  DetectorConfig detector;
  std::vector<TagSpec> tags;
  std::vector<BundleSpec> bundles;
};

// Parses YAML text / a YAML file. Throws modex::Error naming the field and
// what was expected (unknown family, non-positive size, duplicate id or name,
// one id given two different sizes, ...).
TrackerConfig parseTrackerConfig(const std::string& yaml_text);
TrackerConfig loadTrackerConfig(const std::string& path);

// Checks a config built in code the same way the parser does; throws modex::Error.
void validate(const TrackerConfig& config);

}  // namespace modex::vision

// Forward kinematics on a URDF (through urdfdom): link positions from joint
// positions. The real hand's bridge computes its fingertip state this way, so
// it must agree with the simulator's sites; test_hand_models checks that.
#pragma once
#include <Eigen/Geometry>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace urdf {
class ModelInterface;
}

namespace modex {

class UrdfKinematics {
 public:
  explicit UrdfKinematics(const std::string& urdf_path);  // throws modex::Error
  ~UrdfKinematics();

  const std::vector<std::string>& jointNames() const { return joint_names_; }  // movable joints
  // Pose of `link` in the frame of `base_link`; joints missing from the map are at 0.
  Eigen::Isometry3d linkPose(const std::string& link, const std::string& base_link,
                             const std::map<std::string, double>& joint_positions) const;

 private:
  Eigen::Isometry3d poseInRoot(const std::string& link, const std::map<std::string, double>& q) const;
  std::shared_ptr<urdf::ModelInterface> model_;
  std::vector<std::string> joint_names_;
  std::string path_;
};

}  // namespace modex

#include "modex/core/urdf_kinematics.h"

#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>

#include "modex/core/error.h"

namespace modex {

namespace {
Eigen::Isometry3d toEigen(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).toRotationMatrix();
  return t;
}
}  // namespace

UrdfKinematics::UrdfKinematics(const std::string& urdf_path) : path_(urdf_path) {
  model_ = urdf::parseURDFFile(urdf_path);
  if (!model_) throw Error("cannot parse URDF " + urdf_path);
  for (const auto& [name, joint] : model_->joints_) {
    if (joint->type == urdf::Joint::REVOLUTE || joint->type == urdf::Joint::CONTINUOUS ||
        joint->type == urdf::Joint::PRISMATIC) {
      joint_names_.push_back(name);
    }
  }
}

UrdfKinematics::~UrdfKinematics() = default;

Eigen::Isometry3d UrdfKinematics::poseInRoot(const std::string& link_name,
                                             const std::map<std::string, double>& q) const {
  auto link = model_->getLink(link_name);
  if (!link) throw Error(path_ + ": no link named '" + link_name + "'");
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  while (link->parent_joint) {
    const auto& joint = link->parent_joint;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    const auto it = q.find(joint->name);
    const double value = it == q.end() ? 0.0 : it->second;
    const Eigen::Vector3d axis(joint->axis.x, joint->axis.y, joint->axis.z);
    if (joint->type == urdf::Joint::REVOLUTE || joint->type == urdf::Joint::CONTINUOUS) {
      motion.linear() = Eigen::AngleAxisd(value, axis.normalized()).toRotationMatrix();
    } else if (joint->type == urdf::Joint::PRISMATIC) {
      motion.translation() = value * axis;
    }
    pose = toEigen(joint->parent_to_joint_origin_transform) * motion * pose;
    link = model_->getLink(joint->parent_link_name);
  }
  return pose;
}

Eigen::Isometry3d UrdfKinematics::linkPose(const std::string& link, const std::string& base_link,
                                           const std::map<std::string, double>& q) const {
  return poseInRoot(base_link, q).inverse() * poseInRoot(link, q);
}

}  // namespace modex

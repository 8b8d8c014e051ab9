// The paper's real-world objects (cube, orange, cylinder) resting in the
// upturned XHAND: the scenes scripts/generate_hand_models.py writes as
// models/xhand/scene_<object>.xml from config/tags/objects.yaml. What
// sim_hand_node needs to serve one behind the hand interface (as InHandSim
// serves the MyoHand's in-hand tasks), plus the object's ground-truth pose,
// which goes to evaluation and to the simulated camera, never to the tracker.
// ROS-free.
#pragma once
#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"
#include "modex/core/sim_hand.h"

namespace modex {

// The objects with a scene (from the files there), sorted.
std::vector<std::string> objectSceneNames(const std::string& package_root = defaultPackageRoot());
// models/xhand/scene_<object>.xml, absolute. An unknown object: modex::Error listing the known ones.
std::string objectScenePath(const std::string& object, const std::string& package_root = defaultPackageRoot());

class ObjectScene {
 public:
  // Compiles the scene and checks it against the XHAND's YAML (actuators,
  // joints, fingertip sites, hand frame) and for its object (a body "object"
  // with a free joint). Errors: modex::Error naming the scene and what is wrong.
  explicit ObjectScene(const std::string& object, const std::string& package_root = defaultPackageRoot());
  ~ObjectScene();
  ObjectScene(const ObjectScene&) = delete;
  ObjectScene& operator=(const ObjectScene&) = delete;

  const std::string& object() const { return object_; }
  const std::string& path() const { return path_; }
  const HandDescription& description() const { return hand_; }
  const std::vector<std::string>& jointNames() const { return joint_names_; }  // the hand's, scene order
  double timestep() const { return model_->opt.timestep; }
  int actionDim() const { return hand_.action_dim; }

  // The scene's start (the object dropped from 2 mm onto the palm, the zero
  // action held), time 0. The same seed, the same episode (nothing is random yet).
  void reset(std::uint64_t seed);
  // As SimHand::setAction: refused with the reason, the last valid action stays; clipped to [-1, 1].
  bool setAction(const Eigen::VectorXd& action, std::string* reason = nullptr);
  const Eigen::VectorXd& action() const { return action_; }
  void stepFrames(int frames);

  double time() const { return data_->time; }
  HandSnapshot snapshot() const;  // the hand's joints and fingertips (hand frame), as SimHand's
  Eigen::Isometry3d handFrame() const;
  // Ground truth: the object's frame (the tracker's object frame) in the world.
  Eigen::Isometry3d objectPose() const;
  Eigen::Vector3d objectLinearVelocity() const;   // world, m/s
  Eigen::Vector3d objectAngularVelocity() const;  // world, rad/s
  // Puts the object there at rest (a test or a scripted experiment moving it by
  // hand). Refused (false, reason; nothing changed) for a non-finite pose.
  bool setObjectPose(const Eigen::Isometry3d& world_T_object, std::string* reason = nullptr);

  // For rollouts on copies of the scene's data (a simulator as the planner's model):
  // the action's controls written into `d`, and the joints and object pose read from one.
  void writeControls(const Eigen::VectorXd& action, mjData* d) const;
  Eigen::VectorXd jointPositionsOf(const mjData* d) const;
  Eigen::Isometry3d objectPoseOf(const mjData* d) const;

  // Whether a camera at `eye` (world) could see one of the object's tags in state `d`
  // (the top one, or any face of a bundle such as the cube's five): its face turned
  // towards the eye (within 70 deg) and every point of a 5 x 5 grid over the middle of
  // its square reached by a straight ray from the eye that meets the object first, no
  // finger in between. Geometry only, no rendering: for the planner's
  // diagnostics (`modex eval rotate-sim`), never for the loop, which has its camera.
  bool tagInSight(const mjData* d, const Eigen::Vector3d& eye) const;

  const mjModel* mj() const { return model_; }
  const mjData* mjdata() const { return data_; }

 private:
  void applyControls();

  std::string object_, path_;
  HandDescription hand_;
  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
  std::vector<std::string> joint_names_;
  std::vector<int> actuators_, joint_qpos_, joint_dof_, tips_;
  int hand_body_ = -1, object_body_ = -1, object_qpos_ = -1, object_dof_ = -1;
  struct Tag {
    int geom = -1, site = -1;  // the sticker "object_tag[_<id>]" and its frame
    double half = 0;           // the sticker's half-size, m
  };
  std::vector<Tag> tags_;  // the top tag first
  Eigen::VectorXd action_;
};

// How far the scene lets random actions turn its object (the scenes were placed by
// it, docs/real_inhand.md): each trial starts from the scene's rest, holds `phases`
// random actions (uniform in [-1, 1], drawn from `seed`) for seconds / phases each, and
// counts when the object ended within 30 mm of its start and upright (its z within
// 25 deg). The kept trials' turns about the object's own z, radians, sorted.
struct RandomActionTurns {
  std::vector<double> turns;  // the kept trials', sorted
};
RandomActionTurns randomActionTurns(ObjectScene& scene, int trials, int phases, double seconds, std::uint32_t seed = 1);

}  // namespace modex

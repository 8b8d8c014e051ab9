// The in-hand scene behind the hand interface: what sim_hand_node needs to
// serve an InHandEnv the way it serves a SimHand (a held, validated action,
// fingertips in the hand frame, the hand's own joints), plus the poses of the
// object and its goal for ROS. ROS-free; all physics stays in InHandEnv.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "modex/core/inhand.h"
#include "modex/core/sim_hand.h"

namespace modex {

// Where the object and its goal are, world frame (z up, palm facing +z).
struct InHandPoses {
  Eigen::Vector3d object_position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond object_orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d object_axis = Eigen::Vector3d::UnitZ();  // unit z axis of the object
  Eigen::Vector3d goal_position = Eigen::Vector3d::Zero();  // eps_ball
  Eigen::Quaterniond goal_orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d goal_axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d marker_position = Eigen::Vector3d::Zero();  // the goal-orientation copy, above the palm
};

class InHandSim {
 public:
  // Unknown task: modex::Error listing the known ones. Starts an episode with
  // reset(seed, variant) (an unknown variant: modex::Error listing the known ones).
  InHandSim(const std::string& task, std::uint64_t seed, const std::string& variant, InHandOptions options = {},
            const std::string& package_root = defaultPackageRoot());

  const HandDescription& description() const { return env_.model().hand(); }
  const std::vector<std::string>& jointNames() const { return joint_names_; }  // the hand's, scene order
  double timestep() const { return env_.model().mj()->opt.timestep; }
  int framesPerStep() const { return env_.options().frames_per_step; }
  int actionDim() const { return env_.actionDim(); }

  // As SimHand::setAction: a wrong length or a non-finite value is refused with
  // the reason and the last valid action stays; values are clipped to [-1, 1].
  bool setAction(const Eigen::VectorXd& action, std::string* reason = nullptr);
  const Eigen::VectorXd& action() const { return action_; }

  // A new episode. `variant` empty: drawn from the seed; `goal` (w, x, y, z)
  // null: drawn from the seed. An unknown variant or a goal that is not a finite
  // unit quaternion is refused (false, reason) with nothing changed. The held
  // action goes back to 0, as SimHand::reset.
  bool reset(std::uint64_t seed, const std::string& variant, const Eigen::Vector4d* goal, std::string* reason);
  // The goal orientation (w, x, y, z); refused as InHandEnv::setGoal, nothing changed.
  bool setGoal(const Eigen::Vector4d& quaternion, std::string* reason);

  // One step (frames_per_step frames) holding the action. Once the episode has
  // ended (dropped or max_steps) refused with the reason, nothing simulated.
  bool step(std::string* reason);
  bool done() const { return env_.done(); }
  int steps() const { return env_.steps(); }
  // Why the episode ended ("dropped ..." or "... steps reached"), or "" while it runs.
  std::string endReason() const;

  double time() const { return env_.mjdata()->time; }
  HandSnapshot snapshot() const;  // fingertips in the hand frame, as SimHand's
  Eigen::VectorXd state() const { return env_.state(); }  // the 21-d task state, world frame
  InHandOutcome outcome() const { return env_.outcome(); }
  InHandPoses poses() const;
  // The hand frame (description().hand_frame, the scene's fixed root body) in the world.
  Eigen::Isometry3d handFrame() const;
  const InHandEnv& env() const { return env_; }

 private:
  void bindIds();

  InHandEnv env_;
  std::string root_;
  Eigen::VectorXd action_;
  std::vector<std::string> joint_names_;
  std::vector<int> joint_ids_;
  const mjModel* bound_ = nullptr;  // the compiled variant the ids were read from
  int hand_body_ = -1;
};

}  // namespace modex

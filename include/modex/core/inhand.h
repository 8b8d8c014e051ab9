// In-hand reorientation on the project's MyoHand (the paper's third experiment,
// MyoSuite's myoHandReorient tasks): ROS-free scenes and environment.
//
// The scenes come from scripts/generate_hand_models.py: a template MJCF
// (models/myohand/inhand.xml) and a table of object variants per task
// (models/myohand/inhand_objects.yaml). Each variant is compiled once, with its
// object geom written into the template, so MuJoCo computes the object's
// inertia and bounding radius itself; the object's resting place on this hand
// is found by simulation at that time. Compiled variants are cached.
#pragma once
#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"

namespace modex {

struct InHandVariant {
  std::string name;
  std::string type;          // MuJoCo geom type: ellipsoid, box, cylinder, capsule
  std::vector<double> size;  // MuJoCo geom size (capsule/cylinder: radius, half length)
  double marker_half = 0;    // top/bot sites at +-marker_half on the object's z axis
};

struct InHandTask {
  enum class Goal { kQuarterTurnZ, kEulerXYZ };
  std::string name;
  int condim = 4;
  Goal goal = Goal::kEulerXYZ;
  double euler_lo[3] = {0, 0, 0}, euler_hi[3] = {0, 0, 0};  // kEulerXYZ: uniform ranges, R = Rx Ry Rz
  std::vector<InHandVariant> variants;
  std::vector<std::string> variantNames() const;
};

// The generated table. Throws modex::Error naming the file and field.
struct InHandTable {
  std::string scene_path;  // absolute
  std::string palm_up_joint;
  double palm_up_angle = 0;
  std::string palm_geom;
  Eigen::Vector3d palm_normal_local = -Eigen::Vector3d::UnitY();  // the palm face's normal, geom frame
  double goal_below_m = 0, target_above_m = 0;
  std::vector<InHandTask> tasks;
  std::vector<std::string> taskNames() const;
  // Unknown names: modex::Error listing the known ones.
  const InHandTask& task(const std::string& name) const;
  const InHandVariant& variant(const InHandTask& task, const std::string& name) const;
};
const InHandTable& inhandTable(const std::string& package_root = defaultPackageRoot());  // read once, cached

// One compiled variant with its resting start state.
class InHandModel {
 public:
  // Compiled and settled on first use, then served from a cache.
  static std::shared_ptr<const InHandModel> load(const std::string& task, const std::string& variant,
                                                 const std::string& package_root = defaultPackageRoot());
  ~InHandModel();
  InHandModel(const InHandModel&) = delete;
  InHandModel& operator=(const InHandModel&) = delete;

  const mjModel* mj() const { return model_; }
  const HandDescription& hand() const { return hand_; }
  const InHandTask& task() const { return task_; }
  const InHandVariant& variant() const { return variant_; }
  // The settled start: the whole qpos (hand relaxed, palm up, object at rest on it).
  const std::vector<double>& startQpos() const { return start_qpos_; }
  Eigen::Vector3d startObjectPosition() const;
  Eigen::Vector3d palmCentre() const { return palm_centre_; }  // on the palm's surface, at the start
  Eigen::Vector3d palmNormal() const { return palm_normal_; }
  double settleSpeed() const { return settle_speed_; }  // m/s, mean over the last 0.25 s of settling

  // ids
  std::vector<int> actuators, fingertip_sites;
  int object_body = -1, object_geom = -1, object_joint = -1, top_site = -1, bot_site = -1;
  int eps_ball_site = -1, target_body = -1, target_mocap = -1, palm_joint = -1;

 private:
  InHandModel() = default;
  mjModel* model_ = nullptr;
  HandDescription hand_;
  InHandTask task_;
  InHandVariant variant_;
  std::vector<double> start_qpos_;
  Eigen::Vector3d palm_centre_ = Eigen::Vector3d::Zero(), palm_normal_ = Eigen::Vector3d::UnitZ();
  double settle_speed_ = 0;
};

// Which object axis the state carries.
enum class InHandAxis {
  kUnit,           // the paper: the object's unit z axis
  kAuthorsScaled,  // the authors' code: (top - bot) / 0.07, the z axis scaled by 2 marker_half / 0.07
};

struct InHandOptions {
  int frames_per_step = 5;  // 0.01 s per step at the 2 ms timestep
  int max_steps = 50;
  double success_cos = 0.95;      // solved: cos(axis, goal axis) above this ...
  double drop_distance_m = 0.075;  // ... and the object within this of eps_ball; beyond it: dropped, episode ends
  double reward_position = 1.0, reward_orientation = 1.0, reward_drop = 5.0;
  // The paper randomises the object's pose per episode (P741); the authors'
  // code never does (false reproduces it). The paper gives no amount: a shift
  // in the palm's plane and a turn about the vertical keep the object resting.
  bool randomise_object_pose = true;
  double pose_shift_m = 0.005;     // uniform in [-s, s] along world x and y
  double pose_turn_rad = 0.2;      // uniform in [-t, t] about world z
  InHandAxis axis = InHandAxis::kUnit;
  // Where an episode starts. kSettled (the project's): hand and object at the rest
  // found by simulation, the object lying on the palm (a box or ellipsoid tips
  // flat). kAuthors: MyoSuite's start orientation (euler (0, 1.27, 0), the z axis
  // 72.8 deg off vertical), the object at rest speed 1 mm clear of the palm above
  // the settled place, so it falls and tips during the episode as in the authors'
  // environment (where about 8 % of the goals are solved at the start).
  enum class Start { kSettled, kAuthors };
  Start start = Start::kSettled;
  // The hand alone, for pretraining its internal model in this pose and step
  // length: the object touches nothing (it falls away) and nothing is dropped,
  // so an episode ends only after max_steps.
  bool hand_only = false;
};

// The 21-dimensional state: 5 fingertips (THtip, IFtip, MFtip, RFtip, LFtip),
// object position, object axis; world frame (z up, palm up, fingers along +x).
constexpr int kInHandStateDim = 21;
constexpr int kInHandObjectPos = 15, kInHandObjectAxis = 18;

struct InHandOutcome {
  double position_error = 0;  // |object - eps_ball|, m
  double cos = 0;             // cos(object axis, goal axis); the axis may be scaled, the cosine is not
  bool dropped = false;       // position_error > drop_distance_m
  bool solved = false;        // cos > success_cos and not dropped
  double reward = 0;          // -w_p |dpos| + w_r cos - w_d dropped (P759)
};

// Success, drop and reward of a state (hand-made or simulated).
InHandOutcome evaluateInHand(const Eigen::VectorXd& state, const Eigen::Vector3d& goal_position,
                             const Eigen::Vector3d& goal_axis, const InHandOptions& options = {});

// Quaternion (w, x, y, z) checks: refused with the reason unless finite and of unit norm (1e-3).
bool checkUnitQuaternion(const Eigen::Vector4d& q, std::string* reason);
Eigen::Vector3d quaternionZAxis(const Eigen::Vector4d& q);  // R(q) (0, 0, 1)
Eigen::Vector4d eulerXYZToQuaternion(double x, double y, double z);  // R = Rx Ry Rz, as MyoSuite's euler2quat

struct InHandStep {
  Eigen::VectorXd state;
  InHandOutcome outcome;
  bool done = false;  // dropped or max_steps reached
};

class InHandEnv {
 public:
  // Unknown task: modex::Error listing the known ones.
  explicit InHandEnv(const std::string& task, InHandOptions options = {},
                     const std::string& package_root = defaultPackageRoot());
  ~InHandEnv();
  InHandEnv(const InHandEnv&) = delete;
  InHandEnv& operator=(const InHandEnv&) = delete;

  // A new episode: the variant ("" = drawn uniformly from the task's, as the
  // paper's type-then-size draw), the goal drawn as the task says and the object
  // pose perturbed (options), all from `seed`: the same seed, the same episode.
  // Unknown variant: modex::Error listing the known ones.
  Eigen::VectorXd reset(std::uint64_t seed, const std::string& variant = "");

  // Replaces the episode's goal orientation. Refused (false, reason; nothing
  // changed) unless the quaternion (w, x, y, z) is finite and of unit norm.
  bool setGoal(const Eigen::Vector4d& quaternion, std::string* reason = nullptr);

  // One step: the 39 muscle actions in [-1, 1] (clipped), mapped as the hand's
  // YAML says, held for frames_per_step frames. A wrong length, a non-finite
  // value, or a step after the episode ended: modex::Error, nothing simulated.
  InHandStep step(const Eigen::VectorXd& action);

  Eigen::VectorXd state() const;
  InHandOutcome outcome() const;
  bool done() const { return done_; }
  int steps() const { return steps_; }
  const std::string& variant() const { return model_->variant().name; }
  const InHandTask& task() const { return task_; }
  const InHandOptions& options() const { return options_; }
  Eigen::Vector4d goalQuaternion() const { return goal_quat_; }
  Eigen::Vector3d goalAxis() const { return quaternionZAxis(goal_quat_); }
  Eigen::Vector3d goalPosition() const;  // eps_ball
  int actionDim() const { return static_cast<int>(model_->actuators.size()); }
  int instabilityCount() const { return data_ ? data_->warning[mjWARN_BADQACC].number : 0; }

  const InHandModel& model() const { return *model_; }
  mjData* mjdata() { return data_; }
  const mjData* mjdata() const { return data_; }
  const mjModel* mjmodel() const { return mj(); }

  // For rollouts on copies of this episode's mjData (SIM+CEM): the task state of
  // such a copy, and an action's controls written into one (clipped and mapped as
  // step() does; the caller checks the action).
  Eigen::VectorXd stateOf(const mjData* d) const;
  void writeControls(const double* action, mjData* d) const;

 private:
  void bind(std::shared_ptr<const InHandModel> model);
  const mjModel* mj() const { return own_model_ ? own_model_ : model_->mj(); }

  InHandTask task_;
  InHandOptions options_;
  std::string root_;
  std::shared_ptr<const InHandModel> model_;
  mjData* data_ = nullptr;
  mjModel* own_model_ = nullptr;  // hand_only: a copy with the object's contacts off
  Eigen::Vector4d goal_quat_{1, 0, 0, 0};
  int steps_ = 0;
  bool done_ = false;
};

}  // namespace modex

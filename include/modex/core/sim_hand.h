// MuJoCo simulation of one hand. One SimModel (the compiled mjModel) is shared
// read-only by any number of SimHands, each with its own mjData, so worker
// threads can simulate side by side.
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

class SimModel : public std::enable_shared_from_this<SimModel> {
 public:
  // Compiles the hand's MJCF and checks it against the YAML: counts, names,
  // hand frame. Throws modex::Error with the file and the mismatch.
  static std::shared_ptr<const SimModel> load(const HandDescription& description);
  ~SimModel();
  SimModel(const SimModel&) = delete;
  SimModel& operator=(const SimModel&) = delete;

  const mjModel* mj() const { return model_; }
  const HandDescription& description() const { return description_; }
  const std::vector<int>& actuatorIds() const { return actuator_ids_; }
  const std::vector<int>& fingertipSiteIds() const { return site_ids_; }
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  const std::vector<int>& jointQposAddresses() const { return joint_qpos_; }
  int handBodyId() const { return hand_body_; }
  double timestep() const { return model_->opt.timestep; }

 private:
  SimModel() = default;
  HandDescription description_;
  mjModel* model_ = nullptr;
  std::vector<int> actuator_ids_, site_ids_, joint_qpos_;
  std::vector<std::string> joint_names_;
  int hand_body_ = -1;
};

// What a control step leaves behind: the internal model's state and more.
struct HandSnapshot {
  double time = 0;
  Eigen::VectorXd fingertips;       // 3 per fingertip, in the hand frame, metres
  Eigen::VectorXd joint_positions;  // radians, in SimModel::jointNames() order
  Eigen::VectorXd joint_velocities;
  Eigen::VectorXd action;           // the normalised action being held
};

enum class FaultKind { kNone, kBroken, kFatigue };

class SimHand {
 public:
  explicit SimHand(std::shared_ptr<const SimModel> model);
  explicit SimHand(const HandDescription& description) : SimHand(SimModel::load(description)) {}
  ~SimHand();
  SimHand(const SimHand&) = delete;
  SimHand& operator=(const SimHand&) = delete;

  const SimModel& model() const { return *model_; }
  const HandDescription& description() const { return model_->description(); }
  int actionDim() const { return model_->description().action_dim; }
  int stateDim() const { return model_->description().state_dim; }

  // Back to the initial pose (joints at 0, clamped into their ranges; the
  // zero action held), time 0, and the random stream seeded: the same seed and
  // the same calls give a bit-identical episode.
  void reset(std::uint64_t seed);

  // Validates and holds a normalised action. A wrong length or a non-finite
  // value is refused with the reason, and the last valid action stays.
  // Values outside [-1, 1] are clipped.
  bool setAction(const Eigen::VectorXd& action, std::string* reason = nullptr);
  const Eigen::VectorXd& action() const { return action_; }

  void stepFrames(int frames);
  void controlStep(Setting setting) { stepFrames(description().skipFrames(setting)); }

  void fingertips(Eigen::VectorXd* out) const;  // resized to stateDim()
  Eigen::VectorXd fingertips() const;
  HandSnapshot snapshot() const;
  double time() const { return data_->time; }

  // A uniform random action in [-1, 1] from the stream reset() seeded.
  Eigen::VectorXd randomAction();

  // Faults for the adaptation study. Broken: the actuator's control is forced
  // to 0 (a muscle relaxes; a position servo targets 0 rad, within its range).
  // Fatigue: its control is scaled by `scale` in [0, 1]. kNone clears it.
  void setFault(int actuator, FaultKind kind, double scale = 1.0);
  void clearFaults();
  FaultKind fault(int actuator) const { return faults_[actuator]; }

  // Times MuJoCo found the state unstable and reset it (should stay 0).
  int instabilityCount() const { return data_->warning[mjWARN_BADQACC].number; }

  mjData* mjdata() { return data_; }
  const mjData* mjdata() const { return data_; }

 private:
  void applyControls();

  std::shared_ptr<const SimModel> model_;
  mjData* data_ = nullptr;
  Eigen::VectorXd action_;
  std::vector<FaultKind> faults_;
  std::vector<double> fault_scale_;
  std::mt19937_64 rng_;
};

}  // namespace modex

// Drives a simulated hand with uniform random actions and measures what a
// user checks first: does it stay stable, and how far do the fingertips reach.
#pragma once
#include <Eigen/Core>

#include "modex/core/sim_hand.h"

namespace modex {

struct RandomDriveReport {
  double sim_seconds = 0;
  long control_steps = 0;
  bool all_finite = true;
  int instabilities = 0;                 // MuJoCo's bad-acceleration resets
  double max_fingertip_speed = 0;        // m/s, over all fingertips
  double max_fingertip_distance = 0;     // m, from the hand frame's origin
  double max_joint_limit_violation = 0;  // rad, how far any joint went past its range
  Eigen::MatrixXd fingertip_min, fingertip_max;  // [fingers x 3], hand frame
  Eigen::VectorXd extent() const;        // per fingertip: diagonal of its bounding box
};

// Holds each random action for the setting's skip frames until sim_seconds pass.
RandomDriveReport driveRandomly(SimHand& hand, Setting setting, double sim_seconds);

// Is the quasi-static setting quasi-static for this hand? Holds random actions
// for the quasi-static skip frames and reports (mean over fingertips, metres):
// drift - how far the tips still move in four more holds of the same action;
// start_dependence - how far apart two hands that started elsewhere end up under the same action.
struct SettlingReport {
  double drift = 0;
  double start_dependence = 0;
  Eigen::VectorXd start_dependence_per_tip;  // [fingertips], the same per fingertip
};
SettlingReport measureSettling(const std::shared_ptr<const SimModel>& model, int samples = 40);

}  // namespace modex
